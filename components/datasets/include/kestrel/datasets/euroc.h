// EuRoC MAV "ASL" folder reader (real datasets and Kestrel simulator sequences).
//
// Layout (DIR may be the sequence folder containing mav0/ or mav0/ itself):
//   mav0/cam0/data.csv   "#timestamp [ns],filename" rows; images in mav0/cam0/data/<file>
//   mav0/cam0/sensor.yaml  T_BS (4x4, maps cam0 coordinates into the body frame), resolution,
//                          intrinsics [fu, fv, cu, cv] (px), distortion_model radtan /
//                          radial-tangential, distortion_coefficients [k1, k2, p1, p2]
//   mav0/cam1/...        same for the right camera
//   mav0/state_groundtruth_estimate0/data.csv   optional EuRoC ground truth (t_ns, p, q_wxyz, ...)
//   calib.yaml           optional, top level: marks an already rectified sequence (simulator);
//                        loaded with StereoCalibration::load and used as is.
//
// Without calib.yaml the calibration is the raw model built from the two sensor.yaml:
// has_raw = true, rectified = false, left/right K (3x3 row-major, px) and D (plumb_bob),
// R_left_to_right / T_left_to_right (metres) with x_right = R x_left + T, computed as
// T_cam1_cam0 = inverse(T_BS_cam1) * T_BS_cam0 — exactly the R, T that cv::stereoRectify takes.
// fx, fy, cx, cy, baseline_m and the per-camera R/P are filled with the cv::stereoRectify
// result (CALIB_ZERO_DISPARITY, alpha = Options::rectify_alpha) so the summary numbers mean
// "after rectification"; the image remapping itself is the Rectifier's job (stereo_depth).
//
// Pairing: cam0 and cam1 rows are paired by nearest time stamp within pair_tolerance_ns
// (mutual nearest neighbours). Rows without partner are counted, not errors. Rows whose
// image file is missing are counted (SourceStats::missing_files); a missing image of a
// paired row is a per-frame problem handled by on_error.
#pragma once

#include <memory>
#include <string>

#include "kestrel/datasets/stereo_source.h"

namespace kestrel::datasets {

struct EurocOptions {
  /// What to do with a frame that cannot be read (missing/corrupt image, malformed row).
  ErrorPolicy on_error = ErrorPolicy::kSkip;
  /// Explicit ground-truth file: TUM (".txt"/".tum": t x y z qx qy qz qw) or EuRoC CSV (".csv").
  /// Empty: mav0/state_groundtruth_estimate0/data.csv when present, else none.
  std::string ground_truth_path;
  /// Max |t_cam0 - t_cam1| of a pair, ns. EuRoC stamps both cameras identically.
  int64_t pair_tolerance_ns = 2'000'000;
  /// alpha of cv::stereoRectify for the summary rectified model (0 = only valid pixels).
  double rectify_alpha = 0.0;
};

/// Calibration of one EuRoC camera from its sensor.yaml. Throws InputError naming the file
/// and the field (T_BS, intrinsics, distortion_coefficients, resolution, ...).
struct EurocCamera {
  Eigen::Isometry3d T_body_sensor = Eigen::Isometry3d::Identity();  ///< T_BS
  int width = 0, height = 0;                                         ///< px
  double fu = 0, fv = 0, cu = 0, cv = 0;                             ///< px
  std::vector<double> distortion;                                    ///< k1 k2 p1 p2 [k3]
  double rate_hz = 0;                                                ///< 0 when absent
};
EurocCamera load_euroc_camera(const std::string& sensor_yaml_path);

/// Raw StereoCalibration from two EuRoC cameras (see the file comment).
StereoCalibration euroc_stereo_calibration(const EurocCamera& left, const EurocCamera& right,
                                           double rectify_alpha = 0.0);

/// True when DIR looks like an EuRoC sequence (DIR/mav0/cam0/data.csv or DIR/cam0/data.csv).
bool is_euroc_dir(const std::string& dir);

class EurocSource : public StereoSource {
 public:
  /// Indexes the sequence (reads CSVs, YAML, ground truth; checks files exist, decodes no image).
  /// Throws InputError for problems that make the whole sequence unusable.
  EurocSource(const std::string& dir, const EurocOptions& options = {});
  ~EurocSource() override;

  std::string format() const override { return "euroc"; }
  const StereoCalibration& calibration() const override;
  std::optional<StereoSample> next() override;
  size_t size_hint() const override;
  const Trajectory& ground_truth() const override;
  Eigen::Isometry3d T_body_left() const override;
  const SourceStats& stats() const override;
  const std::optional<InputError>& error() const override;

  /// True when a top-level calib.yaml marked the sequence as already rectified.
  bool prerectified() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kestrel::datasets
