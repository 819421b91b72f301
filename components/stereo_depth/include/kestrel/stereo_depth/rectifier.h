// Stereo rectification: undistortion + rotation of both raw images onto a common,
// row-aligned pinhole model (OpenCV initUndistortRectifyMap + remap).
#pragma once

#include <opencv2/core.hpp>

#include "kestrel/common/stereo_calibration.h"

namespace kestrel::stereo {

class Rectifier {
 public:
  /// Computes the maps once. With calib.rectified == true the rectifier is the identity (no
  /// copy). With rectified == false and has_raw, uses left/right K, D, R (R1/R2) and P
  /// (P1/P2); when R/P are all zero they are computed with stereoRectify from R/T.
  /// Throws InputError (source "calibration") when the raw model is missing or inconsistent.
  explicit Rectifier(const StereoCalibration& calib);

  /// Rectified model (rectified = true, fx/fy/cx/cy/baseline from P1/P2), what every
  /// downstream consumer (disparity -> point cloud) must use.
  const StereoCalibration& rectified_calibration() const { return rectified_; }
  bool is_identity() const { return identity_; }

  /// Raw images of the calibrated size (throws std::invalid_argument otherwise) ->
  /// rectified images (bilinear).
  void rectify(const cv::Mat& left_raw, const cv::Mat& right_raw, cv::Mat* left, cv::Mat* right) const;

 private:
  StereoCalibration rectified_;
  bool identity_ = true;
  int width_ = 0, height_ = 0;
  cv::Mat map_lx_, map_ly_, map_rx_, map_ry_;
};

}  // namespace kestrel::stereo
