// kestrel stereo disparity | stereo cloud
#include <nlohmann/json.hpp>

#include <cmath>
#include <iostream>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/stereo_depth/image_io.h"
#include "kestrel/stereo_depth/point_cloud.h"
#include "kestrel/stereo_depth/stereo_depth.h"
#include "matcher_args.h"

namespace {

using kestrel::stereo::cli::matcher_flags;

std::vector<std::string> with(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

struct LoadedPair {
  cv::Mat left, right;
};

LoadedPair load_pair(const std::string& lp, const std::string& rp) {
  LoadedPair p{kestrel::stereo::load_gray(lp), kestrel::stereo::load_gray(rp)};
  if (p.left.size() != p.right.size())
    throw kestrel::InputError(rp, "", "size " + std::to_string(p.right.cols) + "x" + std::to_string(p.right.rows) +
                                          " differs from the left image " + std::to_string(p.left.cols) + "x" +
                                          std::to_string(p.left.rows));
  return p;
}

void check_calib_size(const kestrel::StereoCalibration& c, const cv::Mat& img, const std::string& calib_path,
                      const std::string& image_path) {
  if (c.width != img.cols || c.height != img.rows)
    throw kestrel::InputError(image_path, "", "image is " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                                                  " but " + calib_path + " is for " + std::to_string(c.width) + "x" +
                                                  std::to_string(c.height));
}

int run_disparity(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, with({"json"}, matcher_flags()));
  const std::string lp = args.require("left"), rp = args.require("right"), out = args.require("out");
  const std::string calib_path = args.get("calib"), png = args.get("png");
  const bool json = args.flag("json");
  const auto opts = kestrel::stereo::cli::read_matcher_options(args);
  args.reject_unknown();
  LoadedPair pair = load_pair(lp, rp);
  kestrel::stereo::StereoDepthOptions so;
  so.disparity = opts;
  so.cloud.free_ray_stride = 0;
  kestrel::StereoCalibration calib;
  if (!calib_path.empty()) {
    calib = kestrel::StereoCalibration::load(calib_path);
    check_calib_size(calib, pair.left, calib_path, lp);
  } else {
    calib.width = pair.left.cols;
    calib.height = pair.left.rows;
    calib.rectified = true;
  }
  const kestrel::stereo::StereoDepth depth(calib, so);
  const auto res = depth.process(pair.left, pair.right);
  kestrel::stereo::write_pfm(out, res.disparity);
  if (!png.empty()) kestrel::stereo::write_disparity_png(png, res.disparity, static_cast<float>(opts.max_disparity));
  long valid = 0;
  for (int y = 0; y < res.disparity.rows; ++y)
    for (int x = 0; x < res.disparity.cols; ++x) valid += std::isfinite(res.disparity.at<float>(y, x));
  const double density = 100.0 * valid / res.disparity.total();
  if (json) {
    nlohmann::json j = {{"out", out},          {"method", kestrel::stereo::method_name(opts.method)},
                        {"width", res.disparity.cols}, {"height", res.disparity.rows},
                        {"density_percent", density},  {"disparity_ms", res.timings.disparity_ms},
                        {"rectify_ms", res.timings.rectify_ms}, {"simd", depth.matcher().simd_path()}};
    std::cout << j.dump() << "\n";
  } else {
    std::cout << "wrote " << out << " (" << res.disparity.cols << "x" << res.disparity.rows << ", "
              << kestrel::stereo::method_name(opts.method) << ", density " << density << " %, "
              << res.timings.disparity_ms << " ms, simd " << depth.matcher().simd_path() << ")\n";
  }
  return kestrel::cli::kOk;
}

int run_cloud(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, with({"json"}, matcher_flags()));
  const std::string lp = args.require("left"), rp = args.require("right"), out = args.require("out");
  const std::string calib_path = args.require("calib");
  const bool json = args.flag("json");
  const auto opts = kestrel::stereo::cli::read_matcher_options(args);
  kestrel::stereo::StereoDepthOptions so;
  so.disparity = opts;
  so.cloud.max_range_m = args.get_double("max-range", so.cloud.max_range_m);
  so.cloud.voxel_size_m = args.get_double("voxel", 0.0);
  so.cloud.free_ray_stride = static_cast<int>(args.get_int("ray-stride", so.cloud.free_ray_stride));
  const std::string rays_out = args.get("rays-out");
  args.reject_unknown();
  if (!(so.cloud.max_range_m > so.cloud.min_range_m) || so.cloud.voxel_size_m < 0 || so.cloud.free_ray_stride < 0)
    throw kestrel::cli::UsageError("--max-range must be > 0.05, --voxel >= 0, --ray-stride >= 0");
  LoadedPair pair = load_pair(lp, rp);
  const auto calib = kestrel::StereoCalibration::load(calib_path);
  check_calib_size(calib, pair.left, calib_path, lp);
  const kestrel::stereo::StereoDepth depth(calib, so);
  const auto res = depth.process(pair.left, pair.right);
  kestrel::stereo::write_ply(out, res.cloud.points);
  if (!rays_out.empty()) kestrel::stereo::write_ply(rays_out, res.cloud.free_rays);
  if (json) {
    std::cout << nlohmann::json{{"out", out},
                                {"points", res.cloud.points.size()},
                                {"free_rays", res.cloud.free_rays.size()},
                                {"frame", "camera_left_optical_frame"},
                                {"total_ms", res.timings.total_ms}}
                     .dump()
              << "\n";
  } else {
    std::cout << "wrote " << out << ": " << res.cloud.points.size() << " points, " << res.cloud.free_rays.size()
              << " free rays (camera_left_optical_frame), " << res.timings.total_ms << " ms\n";
  }
  return kestrel::cli::kOk;
}

const std::string kDisparityUsage = std::string(
    "kestrel stereo disparity --left L --right R [--calib C.yaml] --out D.pfm [--png V.png] [--json]\n"
    "  Disparity of the left image (PFM float32 px, invalid = +inf). With --calib the raw pair is\n"
    "  rectified first (rectified: false) or used as is (rectified: true).\n") + kestrel::stereo::cli::matcher_usage();
const std::string kCloudUsage = std::string(
    "kestrel stereo cloud --left L --right R --calib C.yaml --out cloud.ply [--max-range 7] [--voxel 0]\n"
    "                     [--ray-stride 8] [--rays-out rays.ply] [--json]\n"
    "  Point cloud (binary PLY, float x y z, metres, camera_left_optical_frame) of the pair;\n"
    "  --rays-out writes the unit free-space ray directions of invalid/too-far pixels.\n") +
    kestrel::stereo::cli::matcher_usage();

}  // namespace

KESTREL_REGISTER_COMMAND("stereo disparity", "disparity map of a stereo pair (BM SAD/SSD/NCC, SGM)",
                         kDisparityUsage.c_str(), run_disparity);
KESTREL_REGISTER_COMMAND("stereo cloud", "point cloud (PLY) of a stereo pair", kCloudUsage.c_str(), run_cloud);
