// One-call stereo depth pipeline for the DDS adapter: raw (or rectified) image pair ->
// rectification -> disparity -> point cloud + free-space rays.
#pragma once

#include <opencv2/core.hpp>

#include "kestrel/common/stereo_calibration.h"
#include "kestrel/stereo_depth/disparity.h"
#include "kestrel/stereo_depth/point_cloud.h"
#include "kestrel/stereo_depth/rectifier.h"

namespace kestrel::stereo {

struct StereoDepthOptions {
  DisparityOptions disparity;
  PointCloudOptions cloud;
};

struct StereoTimings {
  double rectify_ms = 0, disparity_ms = 0, cloud_ms = 0, total_ms = 0;
};

struct StereoDepthOutput {
  cv::Mat left_rectified;  ///< CV_8UC1
  cv::Mat disparity;       ///< CV_32FC1 px, NaN invalid, left rectified image geometry
  PointCloud cloud;        ///< camera_left_optical_frame (rectified), metres
  StereoTimings timings;
};

class StereoDepth {
 public:
  /// `calib` may be raw (rectified = false) or already rectified. Throws InputError for an
  /// unusable calibration and std::invalid_argument for bad options.
  StereoDepth(const StereoCalibration& calib, const StereoDepthOptions& options = {});
  /// Images must have the calibration's size (std::invalid_argument otherwise).
  StereoDepthOutput process(const cv::Mat& left, const cv::Mat& right) const;
  const StereoCalibration& rectified_calibration() const { return rectifier_.rectified_calibration(); }
  const DisparityMatcher& matcher() const { return matcher_; }

 private:
  StereoDepthOptions options_;
  Rectifier rectifier_;
  DisparityMatcher matcher_;
};

}  // namespace kestrel::stereo
