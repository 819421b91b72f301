// Helpers shared by the GraphSlam test files.
#pragma once

#include <filesystem>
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
