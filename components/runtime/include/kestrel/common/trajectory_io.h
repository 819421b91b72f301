// Stamped 6-DoF poses and trajectory files (TUM, KITTI, EuRoC ground-truth CSV).
//
// Convention: a StampedPose holds T_world_body, the pose of the body in the world frame
// (maps body coordinates to world coordinates), time in seconds. For TUM files the
// columns are `t x y z qx qy qz qw`; KITTI files hold a row-major 3x4 [R|t] per line and
// no time (times come from a separate times.txt or are the line index); EuRoC
// state_groundtruth_estimate0/data.csv holds `t_ns, px, py, pz, qw, qx, qy, qz, ...`.
#pragma once

#include <Eigen/Geometry>
#include <fstream>
#include <string>
#include <vector>

namespace kestrel {

struct StampedPose {
  double t = 0.0;  ///< seconds
  Eigen::Isometry3d T_world_body = Eigen::Isometry3d::Identity();
};

using Trajectory = std::vector<StampedPose>;

enum class TrajectoryFormat { kTum, kKitti, kEuroc };

/// "tum", "kitti", "euroc"; throws std::invalid_argument otherwise.
TrajectoryFormat parse_trajectory_format(const std::string& name);

/// Throws InputError naming file and line for malformed rows (wrong column count,
/// non-numeric, NaN, non-unit quaternion beyond 1e-3 before normalisation is tolerated and
/// normalised). Comment lines starting with '#' and blank lines are skipped.
Trajectory read_trajectory(const std::string& path, TrajectoryFormat format);
/// Writes the whole file atomically (temporary file, then rename).
void write_trajectory(const std::string& path, const Trajectory& trajectory, TrajectoryFormat format);

/// Appends poses to a trajectory file as they are produced, so a long flight is not held in
/// memory and a crash keeps every pose written so far (each line is flushed).
class TrajectoryWriter {
 public:
  /// Truncates `path`; throws InputError when it cannot be opened.
  TrajectoryWriter(const std::string& path, TrajectoryFormat format);
  void append(const StampedPose& pose);

 private:
  std::string path_;
  TrajectoryFormat format_;
  std::ofstream out_;
};

}  // namespace kestrel
