// Scripted camera/body trajectories for open-loop sequences.
//
// Waypoints (map frame, metres) are joined by a C1 cubic Hermite spline with
// Catmull-Rom tangents on a time knot vector: segment durations are chord length / speed,
// so the speed is roughly `speed` along the path. Open paths start and end at rest; a
// loop closes smoothly back to the first waypoint. Orientation is yaw-only plus a fixed
// pitch (roll 0): yaw follows the direction of motion (kMotion) or is interpolated from
// per-waypoint yaw values (kWaypoint). Poses are T_map_body (body: x forward, y left,
// z up); the simulated camera is body-aligned (see renderer.h).
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "kestrel/common/trajectory_io.h"

namespace kestrel::sim {

enum class YawMode { kMotion, kWaypoint };

struct TrajectorySpec {
  std::vector<Eigen::Vector3d> waypoints;  ///< map frame, metres
  std::vector<double> yaws;                ///< rad, one per waypoint (kWaypoint only)
  double speed = 1.0;                      ///< m/s, > 0
  YawMode yaw_mode = YawMode::kMotion;
  double pitch = 0.0;  ///< rad, positive = nose down (REP-103 rotation about +y)
  bool loop = false;
};

class ScriptedTrajectory {
 public:
  /// Throws std::invalid_argument for fewer than 2 waypoints, non-positive speed or
  /// coincident consecutive waypoints.
  explicit ScriptedTrajectory(TrajectorySpec spec);

  double duration() const { return knots_.back(); }
  Eigen::Vector3d position(double t) const;
  Eigen::Vector3d velocity(double t) const;  ///< m/s, map frame
  double yaw(double t) const;
  /// T_map_body at time t (clamped to [0, duration]).
  Eigen::Isometry3d pose(double t) const;
  /// Poses at `rate_hz` from 0 to min(duration, max_duration) inclusive of t = 0.
  Trajectory sample(double rate_hz, double max_duration = -1.0) const;
  /// Arc length of the spline (numerical, 1 cm steps).
  double length() const;

 private:
  int segment(double t, double* s, double* h) const;
  TrajectorySpec spec_;
  std::vector<Eigen::Vector3d> points_;    // waypoints (loop: first repeated at the end)
  std::vector<Eigen::Vector3d> tangents_;  // dP/dt at the knots
  std::vector<double> yaw_points_, yaw_tangents_;
  std::vector<double> knots_;
};

/// Builds T_map_body from position, yaw and pitch (roll = 0).
Eigen::Isometry3d pose_from_xyz_ypr(const Eigen::Vector3d& p, double yaw, double pitch = 0.0, double roll = 0.0);

}  // namespace kestrel::sim
