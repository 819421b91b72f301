// Minimal stereo sequence reader used by `kestrel features compare` and `kestrel odometry
// run` until the datasets component (kestrel/datasets/euroc.h) lands; then this becomes a
// thin wrapper over it.
//
// Layouts:
//  - EuRoC: DIR/mav0/cam{0,1}/data.csv + data/*.png + sensor.yaml (T_BS, intrinsics,
//    radtan distortion). Frames are the timestamps present in both data.csv files whose PNG
//    files exist (the shipped excerpt lists more rows than images). Images are rectified
//    with cv::stereoRectify (alpha 0, same size), so frames come out row-aligned.
//    If DIR/calib.yaml exists (kestrel StereoCalibration, e.g. simulator output with
//    rectified: true) it is used instead of sensor.yaml.
//  - KITTI odometry: DIR/image_0, DIR/image_1 (*.png), DIR/calib.txt (P0, P1), DIR/times.txt.
//
// Output: the rectified model (fx, fy, cx, cy, baseline; left optical frame, see
// kestrel/common/stereo_calibration.h) and per frame t (s) + 8-bit gray rectified pair.
// T_body_left_camera holds the EuRoC cam0 extrinsics (identity for other layouts).
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "kestrel/common/stereo_calibration.h"

namespace kestrel::features {

struct StereoFrame {
  double t = 0;          ///< seconds
  int64_t t_ns = 0;
  cv::Mat left, right;   ///< CV_8UC1, rectified
};

class StereoSequence {
 public:
  /// format: "euroc" or "kitti" ("" = detect). Throws kestrel::InputError naming the file
  /// and field for a missing/malformed layout.
  static StereoSequence open(const std::string& dir, const std::string& format = "");

  size_t size() const { return left_files_.size(); }
  /// Loads and rectifies frame i. Throws InputError naming the image file when it is
  /// missing or cannot be decoded.
  StereoFrame frame(size_t i) const;
  const StereoCalibration& rectified() const { return calibration_; }
  const Eigen::Isometry3d& T_body_left_camera() const { return T_body_left_camera_; }
  const std::string& format() const { return format_; }

 private:
  std::string format_;
  std::vector<std::string> left_files_, right_files_;
  std::vector<int64_t> stamps_ns_;
  StereoCalibration calibration_;
  Eigen::Isometry3d T_body_left_camera_ = Eigen::Isometry3d::Identity();
  bool needs_rectification_ = false;
  cv::Mat map_left_x_, map_left_y_, map_right_x_, map_right_y_;
};

}  // namespace kestrel::features
