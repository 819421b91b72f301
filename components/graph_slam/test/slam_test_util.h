// Helpers shared by the GraphSlam test files.
#pragma once

#include <algorithm>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/graph_slam/synthetic.h"

namespace kestrel::graph_slam::testing {

inline double rmse_vs_truth(const std::vector<Eigen::Isometry3d>& est, const Trajectory& gt) {
  double s = 0;
  for (size_t i = 0; i < est.size(); ++i) s += (est[i].translation() - gt[i].T_world_body.translation()).squaredNorm();
  return std::sqrt(s / est.size());
}

inline GraphSlamOptions options_for(const SyntheticWorldOptions& w) {
  GraphSlamOptions o;
  o.camera = w.camera;
  return o;
}

/// 0.8 lap of the default world at 100 keyframes per lap, 200 features (the repeated-scene tests).
inline SyntheticWorldOptions short_lap_world() {
  SyntheticWorldOptions w;
  w.laps = 0.8;
  w.keyframes_per_lap = 100;
  w.max_features = 200;
  return w;
}

/// Appends `count` copies of keyframes 10..13 (four look-alike scenes, over and over), each
/// 0.5 m further along x from the last keyframe. With `shuffle_rng` the 3D points of each copy
/// are shuffled (same appearance, no rigid geometry); without, the copy is geometrically exact
/// (a repeated texture tile that PnP verifies).
inline void append_repeated_scenes(SyntheticSequence& seq, int count, std::mt19937* shuffle_rng) {
  const size_t n = seq.keyframes.size();
  for (int k = 0; k < count; ++k) {
    Keyframe copy = seq.keyframes[10 + (k % 4)];
    const Keyframe& last = seq.keyframes.back();
    copy.id = static_cast<int64_t>(n + k);
    copy.stamp = last.stamp + 0.5;
    copy.T_odom_base = last.T_odom_base;
    copy.T_odom_base.translation().x() += 0.5;
    if (shuffle_rng) std::shuffle(copy.points_camera.begin(), copy.points_camera.end(), *shuffle_rng);
    seq.keyframes.push_back(copy);
  }
}

inline std::string temp(const std::string& name) { return (std::filesystem::temp_directory_path() / name).string(); }

/// A GraphSlam fed with a short synthetic run (fraction of a lap).
inline GraphSlam short_run(double laps, std::vector<Keyframe>* keyframes = nullptr) {
  SyntheticWorldOptions w;
  w.laps = laps;
  const SyntheticSequence seq = make_synthetic_sequence(w);
  GraphSlam slam(options_for(w));
  for (const auto& kf : seq.keyframes) slam.process(kf);
  if (keyframes) *keyframes = seq.keyframes;
  return slam;
}

}  // namespace kestrel::graph_slam::testing
