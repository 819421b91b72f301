#include "kestrel/mission/vehicle.h"

#include <algorithm>
#include <cmath>

namespace kestrel::mission {

Vehicle::Vehicle(const Eigen::Vector3d& position, double yaw, const VehicleLimits& limits,
                 const Eigen::Vector3d& wind_mps)
    : position_(position), yaw_(yaw), limits_(limits), wind_(wind_mps) {}

void Vehicle::step(const VehicleCommand& command, double dt) {
  Eigen::Vector3d desired = command.velocity_map;
  desired.z() = std::clamp(desired.z(), -limits_.max_vertical_speed_mps, limits_.max_vertical_speed_mps);
  if (desired.norm() > limits_.max_speed_mps) desired *= limits_.max_speed_mps / desired.norm();
  Eigen::Vector3d dv = desired - velocity_;
  const double max_dv = limits_.max_accel_mps2 * dt;
  if (dv.norm() > max_dv) dv *= max_dv / dv.norm();
  velocity_ += dv;
  position_ += (velocity_ + wind_) * dt;
  const double rate = std::clamp(command.yaw_rate, -limits_.max_yaw_rate_rps, limits_.max_yaw_rate_rps);
  yaw_ = std::remainder(yaw_ + rate * dt, 2 * M_PI);
}

Eigen::Isometry3d Vehicle::pose() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = position_;
  return T;
}

}  // namespace kestrel::mission
