#include "kestrel/stereo_depth/stereo_depth.h"

#include <opencv2/imgproc.hpp>

#include <chrono>

namespace kestrel::stereo {
namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
cv::Mat gray(const cv::Mat& img) {
  if (img.channels() == 1) return img;
  cv::Mat g;
  cv::cvtColor(img, g, img.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return g;
}
}  // namespace

StereoDepth::StereoDepth(const StereoCalibration& calib, const StereoDepthOptions& options)
    : options_(options), rectifier_(calib), matcher_(options.disparity) {
  // The cloud's no-return rays must know where the matcher's search was cut by the image border.
  if (options_.cloud.search_max_disparity == 0) options_.cloud.search_max_disparity = options.disparity.max_disparity;
}

StereoDepthOutput StereoDepth::process(const cv::Mat& left, const cv::Mat& right) const {
  StereoDepthOutput out;
  const auto t0 = std::chrono::steady_clock::now();
  cv::Mat right_rect;
  rectifier_.rectify(gray(left), gray(right), &out.left_rectified, &right_rect);
  out.timings.rectify_ms = ms_since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  out.disparity = matcher_.compute(out.left_rectified, right_rect);
  out.timings.disparity_ms = ms_since(t1);
  const auto t2 = std::chrono::steady_clock::now();
  out.cloud = disparity_to_cloud(out.disparity, rectifier_.rectified_calibration(), options_.cloud);
  out.timings.cloud_ms = ms_since(t2);
  out.timings.total_ms = ms_since(t0);
  return out;
}

}  // namespace kestrel::stereo
