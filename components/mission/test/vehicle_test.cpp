#include <gtest/gtest.h>

#include "kestrel/mission/path_follower.h"
#include "kestrel/mission/vehicle.h"

namespace kestrel::mission {
namespace {

TEST(Vehicle, RespectsSpeedAndAccelerationLimits) {
  VehicleLimits limits;
  limits.max_speed_mps = 2.0;
  limits.max_accel_mps2 = 1.0;
  Vehicle v(Eigen::Vector3d::Zero(), 0.0, limits);
  VehicleCommand cmd;
  cmd.velocity_map = Eigen::Vector3d(10, 0, 0);
  v.step(cmd, 0.1);
  EXPECT_NEAR(v.velocity().norm(), 0.1, 1e-9) << "acceleration bounded";
  for (int i = 0; i < 100; ++i) v.step(cmd, 0.1);
  EXPECT_NEAR(v.velocity().norm(), 2.0, 1e-9) << "speed bounded";
}

TEST(Vehicle, WindDriftsAHoveringVehicle) {
  Vehicle v(Eigen::Vector3d::Zero(), 0.0, VehicleLimits{}, Eigen::Vector3d(0.5, 0, 0));
  for (int i = 0; i < 10; ++i) v.step(VehicleCommand{}, 0.1);
  EXPECT_NEAR(v.position().x(), 0.5, 1e-9);
}

TEST(PathFollower, FlysAlongAPathToItsEndAndHoversWithout) {
  PathFollower f;
  EXPECT_EQ(f.command(Eigen::Vector3d::Zero(), 0).velocity_map.norm(), 0.0) << "no path: hover";
  std::vector<Eigen::Vector3d> path;
  for (int i = 0; i <= 100; ++i) path.emplace_back(0.1 * i, 0.02 * i, 1.0);
  f.set_path(path);
  Vehicle v(Eigen::Vector3d(0, 0, 1), 0.0, VehicleLimits{});
  for (int i = 0; i < 400; ++i) v.step(f.command(v.position(), v.yaw()), 0.05);
  EXPECT_LT((v.position() - path.back()).norm(), 0.3);
  EXPECT_NEAR(v.yaw(), std::atan2(0.02, 0.1), 0.2) << "yawed towards the motion";
}

}  // namespace
}  // namespace kestrel::mission
