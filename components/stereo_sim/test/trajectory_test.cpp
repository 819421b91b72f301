#include <gtest/gtest.h>

#include <cmath>

#include "kestrel/stereo_sim/trajectory.h"

using namespace kestrel::sim;
using Eigen::Vector3d;

namespace {
TrajectorySpec square(bool loop) {
  TrajectorySpec s;
  s.waypoints = {Vector3d(0, 0, 1), Vector3d(10, 0, 1), Vector3d(10, 10, 2), Vector3d(0, 10, 2)};
  s.speed = 2.0;
  s.loop = loop;
  return s;
}
}  // namespace

TEST(Trajectory, PassesThroughWaypointsAndIsC1) {
  const ScriptedTrajectory traj(square(false));
  EXPECT_NEAR(traj.duration(), (10 + std::sqrt(101.0) + 10) / 2.0, 1e-12);
  EXPECT_TRUE(traj.position(0).isApprox(Vector3d(0, 0, 1)));
  EXPECT_TRUE(traj.position(5.0).isApprox(Vector3d(10, 0, 1)));
  EXPECT_TRUE(traj.position(traj.duration()).isApprox(Vector3d(0, 10, 2)));
  EXPECT_LT(traj.velocity(0).norm(), 1e-12);  // open paths start and end at rest
  EXPECT_LT(traj.velocity(traj.duration()).norm(), 1e-12);
  // Velocity is continuous across the knot at t = 5 and matches finite differences.
  EXPECT_NEAR((traj.velocity(5.0 - 1e-7) - traj.velocity(5.0 + 1e-7)).norm(), 0.0, 1e-5);
  for (double t : {1.0, 4.0, 7.3}) {
    const Vector3d fd = (traj.position(t + 1e-6) - traj.position(t - 1e-6)) / 2e-6;
    EXPECT_NEAR((fd - traj.velocity(t)).norm(), 0.0, 1e-5);
  }
  // Yaw follows the direction of motion, also at rest at the start (limit direction).
  const Vector3d v0 = traj.velocity(1e-5);
  EXPECT_NEAR(traj.yaw(0.0), std::atan2(v0.y(), v0.x()), 1e-3);
  EXPECT_LT(std::abs(traj.yaw(0.0)), 0.3);  // roughly towards the first waypoint
  const Vector3d ve = traj.velocity(traj.duration() - 0.01);
  EXPECT_NEAR(std::remainder(traj.yaw(traj.duration() - 0.01) - std::atan2(ve.y(), ve.x()), 2 * M_PI), 0.0, 1e-9);
  EXPECT_GT(std::abs(traj.yaw(traj.duration() - 0.01)), 2.5);  // flying back along -x
  const Eigen::Isometry3d T = traj.pose(2.0);
  const Vector3d fwd = T.linear().col(0);
  const Vector3d v = traj.velocity(2.0).normalized();
  EXPECT_NEAR(fwd.head<2>().normalized().dot(v.head<2>().normalized()), 1.0, 1e-9);
  EXPECT_NEAR(fwd.z(), 0.0, 1e-12);  // level camera (pitch 0)
}

TEST(Trajectory, LoopClosesSmoothlyAndSamples) {
  const ScriptedTrajectory traj(square(true));
  const double T = traj.duration();
  EXPECT_TRUE(traj.position(T).isApprox(traj.position(0)));
  EXPECT_NEAR((traj.velocity(T) - traj.velocity(0)).norm(), 0.0, 1e-9);
  EXPECT_GT(traj.velocity(0).norm(), 0.5);
  EXPECT_GT(traj.length(), 40.0);
  const auto samples = traj.sample(20.0, 3.0);
  ASSERT_EQ(samples.size(), 61u);
  EXPECT_NEAR(samples.back().t, 3.0, 1e-12);
}

TEST(Trajectory, WaypointYawAndInvalidSpecs) {
  TrajectorySpec s = square(false);
  s.yaw_mode = YawMode::kWaypoint;
  s.yaws = {0.0, M_PI / 2, M_PI, -M_PI / 2};  // -pi/2 == 3pi/2: the short way round
  const ScriptedTrajectory traj(s);
  EXPECT_NEAR(traj.yaw(5.0), M_PI / 2, 1e-9);
  EXPECT_NEAR(std::remainder(traj.yaw(traj.duration()) + M_PI / 2, 2 * M_PI), 0.0, 1e-9);
  TrajectorySpec bad = square(false);
  bad.speed = 0;
  EXPECT_THROW(ScriptedTrajectory{bad}, std::invalid_argument);
  bad = square(false);
  bad.waypoints.resize(1);
  EXPECT_THROW(ScriptedTrajectory{bad}, std::invalid_argument);
  bad = square(false);
  bad.waypoints[1] = bad.waypoints[0];
  EXPECT_THROW(ScriptedTrajectory{bad}, std::invalid_argument);
}
