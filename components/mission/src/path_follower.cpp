#include "kestrel/mission/path_follower.h"

#include <algorithm>
#include <cmath>

namespace kestrel::mission {

VehicleCommand PathFollower::command(const Eigen::Vector3d& position, double yaw) {
  VehicleCommand cmd;
  if (!has_path()) return cmd;
  // Advance the progress index to the closest sample within a window ahead (never backwards,
  // so a path that loops near itself is still followed in order).
  size_t best = progress_;
  double best_d = (path_[progress_] - position).norm();
  for (size_t i = progress_; i < path_.size() && i < progress_ + 200; ++i) {
    const double d = (path_[i] - position).norm();
    if (d < best_d) best_d = d, best = i;
  }
  progress_ = best;
  // Carrot: first sample at least lookahead_m away from the vehicle beyond the closest one.
  size_t carrot = progress_;
  while (carrot + 1 < path_.size() && (path_[carrot] - position).norm() < options_.lookahead_m) ++carrot;
  const Eigen::Vector3d to_carrot = path_[carrot] - position;
  double remaining = best_d;
  for (size_t j = progress_; j + 1 < path_.size(); ++j) remaining += (path_[j + 1] - path_[j]).norm();
  double speed = options_.cruise_speed_mps * std::min(1.0, remaining / options_.slow_radius_m);
  speed = std::max(speed, std::min(0.15, remaining));
  const Eigen::Vector3d horizontal(to_carrot.x(), to_carrot.y(), 0.0);
  double heading_error = 0.0;
  if (horizontal.norm() > 0.2) heading_error = std::remainder(std::atan2(horizontal.y(), horizontal.x()) - yaw, 2 * M_PI);
  cmd.yaw_rate = options_.yaw_gain * heading_error;
  // Keep the camera looking where the vehicle goes: slow down while the heading is far off.
  const double alignment = std::abs(heading_error) > options_.turn_in_place_rad ? 0.1 : std::cos(heading_error);
  if (to_carrot.norm() > 1e-6) cmd.velocity_map = to_carrot.normalized() * speed;
  cmd.velocity_map.head<2>() *= std::max(0.1, alignment);
  return cmd;
}

}  // namespace kestrel::mission
