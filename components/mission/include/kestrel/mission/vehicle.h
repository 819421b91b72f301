// Simulated multirotor: a kinematic point mass with velocity, acceleration and yaw-rate
// limits and an optional wind disturbance. State in `map` (x forward at start, y left, z up),
// metres, seconds, radians. Body frame base_link: x forward, y left, z up; yaw about +z.
#pragma once

#include <Eigen/Geometry>

namespace kestrel::mission {

struct VehicleLimits {
  double max_speed_mps = 1.0;           ///< horizontal + vertical speed limit
  double max_vertical_speed_mps = 0.8;
  double max_accel_mps2 = 1.5;
  double max_yaw_rate_rps = 0.8;
};

struct VehicleCommand {
  Eigen::Vector3d velocity_map = Eigen::Vector3d::Zero();  ///< desired velocity, map frame, m/s
  double yaw_rate = 0.0;                                   ///< rad/s
};

class Vehicle {
 public:
  Vehicle(const Eigen::Vector3d& position, double yaw, const VehicleLimits& limits,
          const Eigen::Vector3d& wind_mps = Eigen::Vector3d::Zero());
  /// Advances by dt seconds, tracking the command within the limits (first-order response
  /// bounded by max_accel); wind adds a drift the controller must correct.
  void step(const VehicleCommand& command, double dt);
  const Eigen::Vector3d& position() const { return position_; }
  const Eigen::Vector3d& velocity() const { return velocity_; }
  double yaw() const { return yaw_; }
  /// T_map_base (level flight: no roll/pitch).
  Eigen::Isometry3d pose() const;

 private:
  Eigen::Vector3d position_;
  Eigen::Vector3d velocity_ = Eigen::Vector3d::Zero();
  double yaw_;
  VehicleLimits limits_;
  Eigen::Vector3d wind_;
};

}  // namespace kestrel::mission
