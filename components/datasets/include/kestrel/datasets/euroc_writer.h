// Writes stereo samples in EuRoC ASL layout, readable by EurocSource (and by the tools of
// the EuRoC ecosystem): mav0/cam{0,1}/data.csv + data/<t_ns>.png + sensor.yaml, optional
// mav0/state_groundtruth_estimate0/data.csv, and calib.yaml at the top for rectified input.
//
// sensor.yaml per camera: T_BS (cam0: T_body_left; cam1: T_body_left * T_left_right),
// resolution, intrinsics [fu, fv, cu, cv], distortion_model radtan and coefficients.
//   raw calibration (has_raw):   K/D per camera, T_left_right = inverse of (R, T)_left_to_right
//   rectified calibration:       fx, fy, cx, cy for both, zero distortion, cam1 at +baseline x,
//                                plus calib.yaml (StereoCalibration::save) so readers know
// Used by `kestrel dataset convert` and `kestrel camera capture`. Files are written as
// samples arrive; CSVs are flushed by close() (also called by the destructor).
#pragma once

#include <Eigen/Geometry>
#include <fstream>
#include <string>

#include "kestrel/datasets/stereo_source.h"

namespace kestrel::datasets {

class EurocWriter {
 public:
  /// Creates DIR/mav0/... (DIR may exist but must not already hold mav0/cam0/data.csv).
  /// Throws InputError naming the path when it cannot be written.
  EurocWriter(const std::string& dir, const StereoCalibration& calibration,
              const Eigen::Isometry3d& T_body_left = Eigen::Isometry3d::Identity(), double rate_hz = 0.0);
  ~EurocWriter();

  /// Writes both PNGs and the CSV rows; time stamps must increase.
  void write(const StereoSample& sample);
  /// EuRoC ground-truth CSV (t_ns, p, q_wxyz) of T_world_body.
  void write_ground_truth(const Trajectory& trajectory);
  void close();
  size_t frames_written() const { return frames_; }

 private:
  std::string dir_;
  std::string cam_dir_[2];
  std::ofstream csv_[2];
  int width_, height_;
  int64_t last_t_ns_ = -1;
  size_t frames_ = 0;
};

}  // namespace kestrel::datasets
