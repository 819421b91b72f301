// A stream of time-stamped stereo image pairs plus the calibration and (optionally) the
// ground truth that describe it. Implemented by the EuRoC and KITTI readers
// (euroc.h, kitti.h) and by the V4L2 camera (kestrel/stereo_camera/v4l2_stereo_camera.h),
// so a player, a benchmark or a DDS adapter is the same loop for files and hardware:
//
//   auto source = kestrel::datasets::open_stereo_source(dir, {});
//   kestrel::datasets::PlaybackClock clock(kestrel::datasets::parse_playback_mode("realtime"));
//   while (auto sample = source->next()) {
//     if (clock.wait_next(sample->sequence, sample->t_ns) != ReleaseResult::kReleased) break;
//     publish(*sample);            // camera_left_optical_frame / camera_right_optical_frame
//   }
//   if (source->error()) return kestrel::cli::kBadInput;   // on_error: stop ended the stream
//
// Errors: problems found while opening (missing data.csv, malformed sensor.yaml/calib.txt)
// throw kestrel::InputError from the constructor. Problems with a single frame (missing or
// corrupt image, malformed CSV row) follow the source's ErrorPolicy: kSkip logs a warning,
// records the problem in stats().problems and continues with the next frame; kStop ends the
// stream (next() returns nullopt) and error() holds the InputError. next() never throws for
// per-frame problems.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "kestrel/common/error.h"
#include "kestrel/common/stereo_calibration.h"
#include "kestrel/common/trajectory_io.h"

namespace kestrel::datasets {

/// One stereo pair. Images are 8-bit single-channel (CV_8UC1), left = reference camera.
/// Raw EuRoC images are distorted/unrectified (calibration().rectified == false); KITTI and
/// simulator images are already rectified.
struct StereoSample {
  int64_t t_ns = 0;      ///< Capture time of the left image, ns (dataset clock or CLOCK_MONOTONIC).
  cv::Mat left;          ///< CV_8UC1, calibration().width x height
  cv::Mat right;         ///< CV_8UC1, same size
  int64_t sequence = 0;  ///< 0, 1, 2, ... in delivery order (skipped frames consume no number).
};

enum class ErrorPolicy { kSkip, kStop };
/// "skip" or "stop"; throws std::invalid_argument otherwise.
ErrorPolicy parse_error_policy(const std::string& text);
const char* to_string(ErrorPolicy policy);

/// Counters of what a source found and delivered; filled while opening (rows, pairing,
/// missing files) and updated by next() (delivered, skipped, problems).
struct SourceStats {
  size_t left_rows = 0;           ///< frames listed for the left camera (cam0/data.csv rows, times.txt lines)
  size_t right_rows = 0;          ///< frames listed for the right camera
  size_t paired = 0;              ///< pairs in the stream index
  size_t unpaired_left = 0;       ///< left rows without a right partner within tolerance
  size_t unpaired_right = 0;
  size_t missing_files = 0;       ///< listed images that do not exist (paired or not)
  size_t missing_unpaired = 0;    ///< ... of which belong to unpaired rows (cannot affect the stream)
  int64_t first_t_ns = 0;         ///< time of the first / last indexed pair (0 when none)
  int64_t last_t_ns = 0;
  size_t delivered = 0;           ///< samples returned by next()
  size_t skipped = 0;             ///< frames dropped by the skip policy
  std::vector<std::string> problems;  ///< every per-frame problem, "file: field: message"
  std::vector<std::string> notes;     ///< harmless findings (e.g. missing images of unpaired rows)
};

class StereoSource {
 public:
  virtual ~StereoSource() = default;

  /// "euroc", "kitti", "v4l2".
  virtual std::string format() const = 0;
  /// Calibration of the images next() yields (raw model with has_raw for EuRoC).
  virtual const StereoCalibration& calibration() const = 0;
  /// Next pair in time order; nullopt at end of stream or when the stop policy hit an error.
  virtual std::optional<StereoSample> next() = 0;
  /// Number of pairs the stream is expected to deliver (0 = unknown, e.g. a live camera).
  virtual size_t size_hint() const { return 0; }

  /// Ground truth as T_world_body per time stamp (seconds); empty when the source has none.
  /// EuRoC: body = IMU/body frame of the dataset (see T_body_left()); KITTI: body = left camera.
  virtual const Trajectory& ground_truth() const { return no_ground_truth_; }
  bool has_ground_truth() const { return !ground_truth().empty(); }
  /// Pose of the left camera optical frame in the ground-truth body frame (EuRoC cam0 T_BS).
  virtual Eigen::Isometry3d T_body_left() const { return Eigen::Isometry3d::Identity(); }

  virtual const SourceStats& stats() const = 0;
  /// Set when the stop policy ended the stream.
  virtual const std::optional<InputError>& error() const = 0;

 private:
  Trajectory no_ground_truth_;
};

}  // namespace kestrel::datasets
