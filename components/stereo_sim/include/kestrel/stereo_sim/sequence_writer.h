// Writes a rendered stereo sequence in the EuRoC MAV "ASL" layout, so the same reader
// that plays the real EuRoC dataset plays simulated sequences:
//   <out>/mav0/cam0/data/<t_ns>.png, cam0/data.csv ("#timestamp [ns],filename"),
//   cam0/sensor.yaml (T_BS, rate_hz, resolution, pinhole intrinsics [fu, fv, cu, cv],
//   radial-tangential distortion, all zero: the images are already rectified), cam1/...,
//   mav0/state_groundtruth_estimate0/{data.csv,sensor.yaml}, mav0/body.yaml,
//   <out>/groundtruth.tum (t x y z qx qy qz qw of T_map_body) and <out>/calib.yaml.
// Body frame = the simulated vehicle's base_link (x forward, y left, z up); cam0 is
// body-aligned at the body origin, cam1 is `baseline` to its right. EuRoC's T_BS maps
// sensor (optical) coordinates into the body frame.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/trajectory.h"

namespace kestrel::sim {

struct SequenceOptions {
  double rate_hz = 20.0;           ///< camera rate
  double duration_s = -1.0;        ///< < 0: the whole trajectory
  int64_t start_ns = 1000000000;   ///< timestamp of the frame at simulation time 0
};

struct SequenceSummary {
  size_t frames = 0;
  double duration_s = 0.0;
  double path_length_m = 0.0;
};

/// EuRoC sensor.yaml text of a rectified pinhole camera.
std::string euroc_camera_yaml(const StereoCalibration& calib, const Eigen::Matrix4d& T_BS, double rate_hz,
                              const std::string& comment);

/// Renders and writes the sequence (creates `out_dir`). `progress(done, total)` is called
/// after each frame. Throws InputError for unwritable paths.
SequenceSummary write_euroc_sequence(const ScriptedTrajectory& trajectory, StereoRenderer& renderer,
                                     const std::string& out_dir, const SequenceOptions& options,
                                     const std::function<void(size_t, size_t)>& progress = {});

}  // namespace kestrel::sim
