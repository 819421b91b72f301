// FeatureExtractor: Kestrel SURF or OpenCV detectors/descriptors behind one interface.
#include "kestrel/features/features.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "kestrel/common/error.h"

namespace kestrel::features {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

const std::vector<std::string>& detector_names() {
  static const std::vector<std::string> names = {"surf", "surf128", "usurf", "usurf128", "sift", "orb",
                                                 "akaze", "kaze", "brisk", "fast", "gftt"};
  return names;
}

bool is_surf(const std::string& name) { return name.find("surf") != std::string::npos; }

}  // namespace

std::vector<std::string> known_methods() {
  return {"surf", "surf128", "usurf", "usurf128", "sift", "orb", "akaze", "kaze", "brisk",
          "fast-orb", "fast-brisk", "gftt-orb", "gftt-brisk", "fast-surf", "gftt-surf", "orb-brisk"};
}

std::vector<int> bucket_keypoints(const std::vector<cv::KeyPoint>& keypoints, const cv::Size& image_size,
                                  const BucketingOptions& options) {
  std::vector<int> order(keypoints.size());
  std::iota(order.begin(), order.end(), 0);
  if (options.cell_size_px <= 0 || options.max_per_cell <= 0) return order;
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return keypoints[a].response > keypoints[b].response; });
  const int cell = options.cell_size_px;
  const int gx = std::max(1, (image_size.width + cell - 1) / cell);
  const int gy = std::max(1, (image_size.height + cell - 1) / cell);
  std::vector<int> count(size_t(gx) * gy, 0);
  std::vector<int> kept;
  kept.reserve(order.size());
  for (int idx : order) {
    const auto& p = keypoints[idx].pt;
    const int cx = std::clamp(int(p.x) / cell, 0, gx - 1), cy = std::clamp(int(p.y) / cell, 0, gy - 1);
    int& n = count[size_t(cy) * gx + cx];
    if (n < options.max_per_cell) {
      ++n;
      kept.push_back(idx);
    }
  }
  return kept;
}

struct FeatureExtractor::Impl {
  std::string detector_name, descriptor_name;
  std::unique_ptr<Surf> surf;           // surf family detector and/or descriptor
  cv::Ptr<cv::Feature2D> detector;      // OpenCV detector (null for SURF)
  cv::Ptr<cv::Feature2D> descriptor;    // OpenCV descriptor (null for SURF)
  bool binary = false;
};

FeatureExtractor::FeatureExtractor(FeatureOptions options) : options_(std::move(options)), impl_(new Impl) {
  std::string method = options_.method;
  std::transform(method.begin(), method.end(), method.begin(), ::tolower);
  std::string det = method, desc;
  const auto dash = method.find('-');
  if (dash != std::string::npos) {
    det = method.substr(0, dash);
    desc = method.substr(dash + 1);
  }
  if (std::find(detector_names().begin(), detector_names().end(), det) == detector_names().end())
    throw std::invalid_argument("unknown feature detector '" + det + "' in method '" + options_.method + "'");
  if (desc.empty()) desc = (det == "fast" || det == "gftt") ? "orb" : det;
  if (desc != det && desc != "orb" && desc != "brisk" && desc != "sift" && desc != "surf" && desc != "surf128")
    throw std::invalid_argument("descriptor '" + desc + "' cannot be combined with detector '" + det + "'");
  if (options_.max_features < 0) throw std::invalid_argument("max_features must be >= 0");
  impl_->detector_name = det;
  impl_->descriptor_name = desc;

  const int n = options_.max_features > 0 ? options_.max_features : 100000;
  if (is_surf(det) || is_surf(desc)) {
    SurfOptions so = options_.surf;
    so.max_features = 0;
    so.extended = (det.find("128") != std::string::npos) || desc.find("128") != std::string::npos;
    so.upright = det.rfind("usurf", 0) == 0;
    impl_->surf = std::make_unique<Surf>(so);
  }
  if (det == "sift") impl_->detector = cv::SIFT::create(n);
  else if (det == "orb") impl_->detector = cv::ORB::create(n);
  else if (det == "akaze") impl_->detector = cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3, float(options_.akaze_threshold));
  else if (det == "kaze") impl_->detector = cv::KAZE::create(false, false, float(options_.kaze_threshold));
  else if (det == "brisk") impl_->detector = cv::BRISK::create(options_.brisk_threshold);
  else if (det == "fast") impl_->detector = cv::FastFeatureDetector::create(int(options_.fast_threshold));
  else if (det == "gftt")
    impl_->detector = cv::GFTTDetector::create(n, options_.gftt_quality, options_.gftt_min_distance);

  if (!is_surf(desc)) {
    if (desc == det) impl_->descriptor = impl_->detector;
    else if (desc == "orb") impl_->descriptor = cv::ORB::create(n);
    else if (desc == "brisk") impl_->descriptor = cv::BRISK::create();
    else if (desc == "sift") impl_->descriptor = cv::SIFT::create();
    impl_->binary = desc == "orb" || desc == "brisk" || desc == "akaze";
  }
}

FeatureExtractor::~FeatureExtractor() = default;
FeatureExtractor::FeatureExtractor(FeatureExtractor&&) noexcept = default;
FeatureExtractor& FeatureExtractor::operator=(FeatureExtractor&&) noexcept = default;

bool FeatureExtractor::binary() const { return impl_->binary; }

double FeatureExtractor::surf_threshold() const {
  return impl_->surf && !impl_->detector ? impl_->surf->options().hessian_threshold : 0.0;
}

void FeatureExtractor::set_surf_threshold(double threshold) {
  if (!impl_->surf || impl_->detector)
    throw std::logic_error("set_surf_threshold: detector '" + impl_->detector_name + "' is not SURF");
  impl_->surf->set_hessian_threshold(threshold);
}

FeatureSet FeatureExtractor::process(const cv::Mat& image) {
  if (image.empty()) throw InputError("image", "pixels", "empty image");
  cv::Mat gray;
  if (image.type() == CV_8UC1) gray = image;
  else if (image.type() == CV_8UC3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else throw InputError("image", "type", "expected an 8-bit gray or BGR image");

  timings_ = {};
  FeatureSet out;
  out.binary = impl_->binary;
  auto t0 = Clock::now();
  std::vector<cv::KeyPoint> keypoints;
  if (impl_->detector) {
    impl_->detector->detect(gray, keypoints);
  } else {
    keypoints = impl_->surf->detect(gray);
  }
  last_detected_ = int(keypoints.size());
  // Spread (bucketing) then keep the strongest.
  std::vector<int> keep = bucket_keypoints(keypoints, gray.size(), options_.bucketing);
  if (options_.max_features > 0 && int(keep.size()) > options_.max_features) {
    std::stable_sort(keep.begin(), keep.end(),
                     [&](int a, int b) { return keypoints[a].response > keypoints[b].response; });
    keep.resize(options_.max_features);
  }
  if (keep.size() != keypoints.size()) {
    std::vector<cv::KeyPoint> kept;
    kept.reserve(keep.size());
    for (int i : keep) kept.push_back(keypoints[i]);
    keypoints.swap(kept);
  }
  timings_.detect_ms = ms_since(t0);

  t0 = Clock::now();
  if (impl_->descriptor) {
    impl_->descriptor->compute(gray, keypoints, out.descriptors);  // may drop border keypoints
  } else if (impl_->detector) {
    impl_->surf->compute(gray, keypoints, out.descriptors);
  } else {
    impl_->surf->compute_on_last_image(keypoints, out.descriptors);
  }
  if (out.descriptors.empty()) {
    out.descriptors.create(0, impl_->binary ? 32 : (impl_->surf ? impl_->surf->descriptor_size() : 128),
                           impl_->binary ? CV_8U : CV_32F);
    keypoints.clear();
  }
  // Only SURF's class_id is a Laplacian sign; others (AKAZE/KAZE use it for the layer) must
  // not gate matching.
  if (!is_surf(impl_->detector_name))
    for (auto& kp : keypoints) kp.class_id = -1;
  if (!impl_->binary && out.descriptors.type() != CV_32F) out.descriptors.convertTo(out.descriptors, CV_32F);
  timings_.describe_ms = ms_since(t0);
  out.keypoints = std::move(keypoints);
  return out;
}

}  // namespace kestrel::features
