// Synthetic keyframe sequences for tests and `kestrel bench slam`: a camera flying laps of a
// circle through a ring of landmarks with random unit descriptors. Observations are real
// pinhole projections (pixel noise), depths carry noise, descriptors carry noise, and the
// odometry is the ground truth corrupted by per-keyframe random motion errors (drift).
#pragma once

#include <cstdint>
#include <vector>

#include "kestrel/common/trajectory_io.h"
#include "kestrel/graph_slam/graph_slam.h"

namespace kestrel::graph_slam {

struct SyntheticWorldOptions {
  uint32_t seed = 1;
  int landmarks = 3000;
  double path_radius = 15.0;     ///< m
  double band_inner = 3.0;       ///< landmarks between radius +- [inner, outer] of the path
  double band_outer = 12.0;
  int keyframes_per_lap = 120;
  double laps = 2.0;
  int descriptor_dim = 64;
  bool binary = false;           ///< 32-byte binary descriptors instead of float
  double descriptor_noise = 0.04;///< per component (float) / bit flip probability (binary)
  double pixel_noise = 0.5;      ///< px
  int max_features = 300;
  double odom_sigma_translation = 0.03;  ///< m per keyframe
  double odom_sigma_rotation = 0.004;    ///< rad per keyframe
  CameraIntrinsics camera{450, 450, 376, 240};
  int image_width = 752, image_height = 480;
};

struct SyntheticSequence {
  std::vector<Keyframe> keyframes;  ///< T_odom_base = drifting odometry
  Trajectory ground_truth;          ///< T_world_base per keyframe (stamp = keyframe stamp)
};

SyntheticSequence make_synthetic_sequence(const SyntheticWorldOptions& options);

}  // namespace kestrel::graph_slam
