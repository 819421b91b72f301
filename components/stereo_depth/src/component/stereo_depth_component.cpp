// stereo_depth: the DDS adapter of the stereo depth library. /stereo/frame (StereoFrame_) ->
// StereoDepth::process -> /stereo/points, /stereo/free_rays (PointCloud2 x,y,z float32) and
// optionally /stereo/disparity (Image 32FC1), all with the input frame's stamp so downstream
// components pair them by stamp. The StereoDepth (rectification maps, matcher) is built from the
// frame's CameraInfos and rebuilt only when they change. Bad frames are dropped, never fatal.
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/rt/component.h"
#include "kestrel/rt/convert.h"
#include "kestrel/stereo_depth/stereo_depth.h"

namespace kestrel::stereo {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using Cloud = sensor_msgs_msg_dds__PointCloud2_;
using Image = sensor_msgs_msg_dds__Image_;

constexpr const char* kFrameId = "camera_left_optical_frame";
constexpr const char* kSource = "stereo/frame";
constexpr size_t kMaxLoggedErrors = 64;  // distinct messages; beyond that only counted

// Row padding a camera driver may add (SIMD-aligned allocators pad to at most 64 bytes).
constexpr uint64_t kMaxRowPadding = 64;

// Grey 8-bit view/copy of one image of the frame. The library converts BGR itself, but rgb8
// needs the other channel order and 32FC1 is not a camera image. The size limit comes first, so
// nothing is converted or allocated for an oversized image.
cv::Mat gray_image(const Image& image, const std::string& source, uint32_t max_width, uint32_t max_height) {
  if (image.width > max_width || image.height > max_height)
    throw InputError(source, "width/height",
                     std::to_string(image.width) + "x" + std::to_string(image.height) + " exceeds max_image_width x " +
                         "max_image_height " + std::to_string(max_width) + "x" + std::to_string(max_height));
  const cv::Mat view = rt::image_view(image, source);  // validates encoding, size, step, data length
  // image_view accepts any data beyond step * height and any step: sensor_msgs/Image defines
  // data as exactly step * height bytes, and a huge step is a huge sample for a small image.
  const uint64_t row_bytes = static_cast<uint64_t>(image.width) * view.elemSize();
  if (image.step > row_bytes + kMaxRowPadding)
    throw InputError(source, "step",
                     "row step " + std::to_string(image.step) + " exceeds width * pixel size " + std::to_string(row_bytes) +
                         " by more than " + std::to_string(kMaxRowPadding) + " bytes of padding");
  if (image.data._length != static_cast<uint64_t>(image.step) * image.height)
    throw InputError(source, "data",
                     "holds " + std::to_string(image.data._length) + " bytes, step * height = " +
                         std::to_string(static_cast<uint64_t>(image.step) * image.height));
  if (view.depth() != CV_8U)
    throw InputError(source, "encoding", "'" + rt::get_string(image.encoding) + "' is not a camera image (mono8, rgb8, bgr8)");
  if (view.channels() == 1) return view;
  cv::Mat g;
  cv::cvtColor(view, g, rt::get_string(image.encoding) == "rgb8" ? cv::COLOR_RGB2GRAY : cv::COLOR_BGR2GRAY);
  return g;
}

// Everything of the frame the StereoDepth is built from; a change triggers a rebuild. NaN never
// compares equal, so a NaN calibration always goes through calibration_from_frame (and fails there).
std::vector<double> calibration_key(const Frame& f) {
  std::vector<double> key = {static_cast<double>(f.rectified), f.baseline};
  for (const auto* info : {&f.left_info, &f.right_info}) {
    key.push_back(info->width);
    key.push_back(info->height);
    key.insert(key.end(), info->k, info->k + 9);
    key.insert(key.end(), info->r, info->r + 9);
    key.insert(key.end(), info->p, info->p + 12);
    key.push_back(static_cast<double>(info->d._length));
    if (info->d._length) key.insert(key.end(), info->d._buffer, info->d._buffer + info->d._length);
  }
  return key;
}

std::vector<Eigen::Vector3f> to_eigen(const std::vector<PointXYZ>& points) {
  std::vector<Eigen::Vector3f> out(points.size());
  for (size_t i = 0; i < points.size(); ++i) out[i] = Eigen::Vector3f(points[i].x, points[i].y, points[i].z);
  return out;
}

class StereoDepthComponent : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    const Parameters& p = node.params();
    DisparityOptions& d = options_.disparity;
    const DisparityOptions dd;
    const std::string method = p.get_choice("method", method_name(dd.method), {"bm-sad", "bm-ssd", "bm-ncc", "sgm"});
    d.method = parse_method(method);
    d.min_disparity = static_cast<int>(p.get_int("min_disparity", dd.min_disparity, 0, 240));
    d.max_disparity = static_cast<int>(p.get_int("max_disparity", dd.max_disparity, 16, 256));
    d.block_size = static_cast<int>(p.get_int("block_size", dd.block_size, 3, 31));
    d.prefilter = p.get_bool("prefilter", dd.prefilter);
    d.prefilter_cap = static_cast<int>(p.get_int("prefilter_cap", dd.prefilter_cap, 1, 63));
    d.sgm_paths = static_cast<int>(p.get_int("sgm_paths", dd.sgm_paths, 4, 8));
    d.sgm_cost = parse_sgm_cost(p.get_choice("sgm_cost", "census", {"census", "bt"}));
    d.p1 = static_cast<int>(p.get_int("p1", dd.p1, 1, 189));
    d.p2 = static_cast<int>(p.get_int("p2", dd.p2, 2, 190));
    d.uniqueness_ratio = static_cast<int>(p.get_int("uniqueness", dd.uniqueness_ratio, -1, 100));
    d.lr_check = p.get_bool("lr_check", dd.lr_check);
    d.lr_max_diff = static_cast<int>(p.get_int("lr_max_diff", dd.lr_max_diff, 0, 256));
    d.speckle_window = static_cast<int>(p.get_int("speckle", dd.speckle_window, 0, 1 << 20));
    d.speckle_range = static_cast<float>(p.get_double("speckle_range", dd.speckle_range, 0.0, 256.0));
    d.subpixel = p.get_bool("subpixel", dd.subpixel);
    d.threads = static_cast<int>(p.get_int("threads", dd.threads, 1, 2));
    d.force_scalar = p.get_bool("scalar", dd.force_scalar);
    if ((d.max_disparity - d.min_disparity) % 16 != 0 || d.max_disparity <= d.min_disparity)
      p.fail("max_disparity", "max_disparity - min_disparity must be a positive multiple of 16 (got " +
                                  std::to_string(d.max_disparity - d.min_disparity) + ")");
    if (d.p2 <= d.p1) p.fail("p2", "must be larger than p1 (" + std::to_string(d.p1) + ")");
    if (d.sgm_paths != 4 && d.sgm_paths != 8) p.fail("sgm_paths", "must be 4 or 8");
    if (d.block_size % 2 == 0) p.fail("block_size", "must be odd");

    PointCloudOptions& c = options_.cloud;
    const PointCloudOptions cd;
    c.max_range_m = p.get_double("max_range_m", cd.max_range_m, 0.1, 1000.0);
    c.min_range_m = p.get_double("min_range_m", cd.min_range_m, 0.0, 1000.0);
    if (c.min_range_m >= c.max_range_m) p.fail("min_range_m", "must be smaller than max_range_m");
    c.voxel_size_m = p.get_double("voxel_size_m", cd.voxel_size_m, 0.0, 100.0);
    c.free_ray_stride = static_cast<int>(p.get_int("free_ray_stride", cd.free_ray_stride, 0, 1024));
    c.free_ray_window_px = static_cast<int>(p.get_int("free_ray_window_px", cd.free_ray_window_px, 0, 256));
    c.free_ray_margin_px = p.get_double("free_ray_margin_px", cd.free_ray_margin_px, 0.0, 64.0);
    c.free_ray_margin_m = p.get_double("free_ray_margin_m", cd.free_ray_margin_m, 0.0, 10.0);
    c.pixel_stride = static_cast<int>(p.get_int("pixel_stride", cd.pixel_stride, 1, 1024));
    publish_disparity_ = p.get_bool("publish_disparity", false);
    // Above every camera Kestrel supports (640x480, EuRoC 752x480, KITTI 1242x376, 1080p) with
    // room; a larger frame would make the matcher allocate width * height * disparities costs.
    max_width_ = static_cast<uint32_t>(p.get_int("max_image_width", 1920, 16, 16384));
    max_height_ = static_cast<uint32_t>(p.get_int("max_image_height", 1200, 16, 16384));
    const rt::Qos qos = rt::Qos::by_name(
        p.get_choice("qos", "sensor", {"sensor", "state", "map", "events", "log", "keep_all"}));
    try {
      const DisparityMatcher check(d);  // remaining cross-field rules (e.g. 16-bit SAD sums)
      simd_ = check.simd_path();
    } catch (const std::invalid_argument& e) {
      p.fail(d.method == MatchMethod::kBmSad ? "block_size" : "method", e.what());
    }

    points_pub_ = node.create_publisher<Cloud>("stereo/points", qos);
    rays_pub_ = node.create_publisher<Cloud>("stereo/free_rays", qos);
    if (publish_disparity_)
      disparity_pub_ = node.create_publisher<Image>("stereo/disparity", qos);
    sub_ = node.create_subscription<Frame>("stereo/frame", qos,
                                           [this](const rt::MessagePtr<Frame>& f) { on_frame(f); });
    KLOG_INFO(node.name(), method_name(d.method) << " " << d.min_disparity << ".." << d.max_disparity
                                                 << " px, simd " << simd_ << ", qos " << qos.describe());
    node.set_status("waiting for frames");
  }

 private:
  void on_frame(const rt::MessagePtr<Frame>& frame) {
    rt::ScopedTimer total(node_->timing("total"));
    const Frame& f = *frame;
    try {
      const cv::Mat left = gray_image(f.left, std::string(kSource) + ".left", max_width_, max_height_);
      const cv::Mat right = gray_image(f.right, std::string(kSource) + ".right", max_width_, max_height_);
      if (left.size() != right.size())
        throw InputError(kSource, "right", "size " + std::to_string(right.cols) + "x" + std::to_string(right.rows) +
                                               " differs from the left image " + std::to_string(left.cols) + "x" +
                                               std::to_string(left.rows));
      if (static_cast<uint32_t>(left.cols) != f.left_info.width ||
          static_cast<uint32_t>(left.rows) != f.left_info.height || f.right_info.width != f.left_info.width ||
          f.right_info.height != f.left_info.height)
        throw InputError(kSource, "left_info/right_info", "camera info size differs from the images");
      const StereoDepth& depth = depth_for(f);
      const StereoDepthOutput out = depth.process(left, right);
      node_->timing("rectify").record(out.timings.rectify_ms);
      node_->timing("disparity").record(out.timings.disparity_ms);
      node_->timing("cloud").record(out.timings.cloud_ms);
      publish(f, out);
      ++processed_;
      node_->set_status("ok: " + std::to_string(processed_) + " frames, " + std::to_string(out.cloud.points.size()) +
                          " points" + (dropped_ ? ", " + std::to_string(dropped_) + " bad frames dropped" : ""));
    } catch (const InputError& e) {
      drop(f, e.what());
    } catch (const std::exception& e) {  // invalid_argument from the library, cv::Exception, bad_alloc
      drop(f, e.what());
    }
  }

  const StereoDepth& depth_for(const Frame& f) {
    std::vector<double> key = calibration_key(f);
    if (!depth_ || key != key_) {
      const StereoCalibration calib = rt::calibration_from_frame(f, kSource);
      if (!std::isfinite(calib.baseline_m))  // right P with fx 0 but Tx set
        throw InputError(kSource, "right_info.p", "baseline (-Tx/fx) is not finite");
      auto depth = std::make_unique<StereoDepth>(calib, options_);  // throws before replacing the old one
      const StereoCalibration& r = depth->rectified_calibration();
      KLOG_INFO(node_->name(), (depth_ ? "camera infos changed, rebuilt: " : "built from camera infos: ")
                                   << r.width << "x" << r.height << " fx " << r.fx << " cx " << r.cx << " cy "
                                   << r.cy << " baseline " << r.baseline_m << " m, "
                                   << (f.rectified ? "rectified input" : "raw input, rectifying"));
      depth_ = std::move(depth);
      key_ = std::move(key);
    }
    return *depth_;
  }

  void publish(const Frame& f, const StereoDepthOutput& out) {
    rt::ScopedTimer t(node_->timing("publish"));  // conversion + serialisation for remote readers
    const int64_t stamp = rt::to_ns(f.header.stamp);
    auto points = rt::make_message<Cloud>();
    rt::fill_cloud_xyz(*points, to_eigen(out.cloud.points), stamp, kFrameId);
    auto rays = rt::make_message<Cloud>();
    rt::fill_cloud_xyz(*rays, to_eigen(out.cloud.free_rays), stamp, kFrameId);
    if (disparity_pub_) {
      auto disparity = rt::make_message<Image>();
      rt::fill_image(*disparity, out.disparity, stamp, kFrameId);
      disparity_pub_->publish(disparity);
    }
    rays_pub_->publish(rays);
    points_pub_->publish(points);  // last: a consumer waiting for points has the rest already
  }

  void drop(const Frame& f, const std::string& error) {
    ++dropped_;
    node_->set_status("dropped frame " + std::to_string(f.sequence_number) + " (" + std::to_string(dropped_) +
                      " bad frames dropped, " + std::to_string(processed_) + " ok): " + error);
    if (logged_errors_.size() < kMaxLoggedErrors && logged_errors_.insert(error).second)
      KLOG_WARN(node_->name(), "dropping bad frame " << f.sequence_number << " (further identical errors are not logged): "
                                                     << error);
  }

  rt::Node* node_ = nullptr;
  StereoDepthOptions options_;
  bool publish_disparity_ = false;
  uint32_t max_width_ = 0, max_height_ = 0;
  std::string simd_;
  std::unique_ptr<StereoDepth> depth_;
  std::vector<double> key_;
  std::set<std::string> logged_errors_;
  uint64_t processed_ = 0, dropped_ = 0;
  std::shared_ptr<rt::Publisher<Cloud>> points_pub_, rays_pub_;
  std::shared_ptr<rt::Publisher<Image>> disparity_pub_;
  std::shared_ptr<rt::Subscription<Frame>> sub_;
};

}  // namespace
}  // namespace kestrel::stereo

KESTREL_REGISTER_COMPONENT(kestrel::stereo::StereoDepthComponent, "stereo_depth",
                           "disparity, point cloud and free-space rays from /stereo/frame");
