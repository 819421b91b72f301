// Pure-pursuit path follower on the planner's smoothed path, run on the ESTIMATED pose.
// The vehicle yaws towards its direction of motion so the forward camera sees where it flies,
// slows down before the goal, and hovers when told the path is invalid or stale.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "kestrel/mission/vehicle.h"

namespace kestrel::mission {

struct FollowerOptions {
  double lookahead_m = 1.2;        ///< carrot distance along the path
  double cruise_speed_mps = 1.0;
  double slow_radius_m = 2.0;      ///< start slowing this far from the end of the path
  double yaw_gain = 1.5;           ///< rad/s per rad of heading error
  double turn_in_place_rad = 0.9;  ///< heading errors above this: rotate before moving on
};

class PathFollower {
 public:
  explicit PathFollower(FollowerOptions options = {}) : options_(options) {}
  void set_path(const std::vector<Eigen::Vector3d>& path) { path_ = path; progress_ = 0; }
  void clear() { path_.clear(); progress_ = 0; }
  bool has_path() const { return path_.size() >= 2; }
  /// Velocity/yaw-rate command from the estimated pose; zero (hover) without a path.
  VehicleCommand command(const Eigen::Vector3d& position, double yaw);
  /// Index of the path sample closest to the last query (monotone along the path).
  size_t progress() const { return progress_; }

 private:
  FollowerOptions options_;
  std::vector<Eigen::Vector3d> path_;
  size_t progress_ = 0;
};

}  // namespace kestrel::mission
