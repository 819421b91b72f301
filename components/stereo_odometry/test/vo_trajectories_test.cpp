// The VO accuracy trajectories in config/trajectories/vo_<world>.yaml (issue 5) must be long enough to
// measure drift (>= 60 s), fly like a small multirotor (<= 2.2 m/s, no yaw spins) and keep clear of
// every obstacle, including the walking people at the time they are there.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

#include "kestrel/stereo_sim/world.h"

namespace {

using kestrel::sim::ScriptedTrajectory;
using kestrel::sim::World;

double obstacle_distance(const World& w, const Eigen::Vector3d& p, double t) {
  double d = std::numeric_limits<double>::infinity();
  for (const kestrel::sim::Primitive& prim : w.primitives_at(t)) d = std::min(d, signed_distance(prim, p));
  return d;
}

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

TEST(VoTrajectories, EveryShippedWorldHasASafeMinuteLongTrajectory) {
  for (const std::string& name : kestrel::sim::shipped_worlds()) {
    const std::string path = "config/trajectories/vo_" + name + ".yaml";
    ASSERT_TRUE(std::filesystem::is_regular_file(path)) << "missing " << path;
    const World world = World::load(kestrel::sim::resolve_world_path(name));
    const ScriptedTrajectory traj(kestrel::sim::load_trajectory_file(path));
    EXPECT_GE(traj.duration(), 60.0) << path;
    double min_clearance = 1e9, min_z = 1e9, max_speed = 0, max_yaw_rate = 0, t_min = 0, t_yaw = 0;
    const double dt = 0.05;
    for (double t = 0; t <= traj.duration(); t += dt) {
      const Eigen::Vector3d p = traj.position(t);
      const double c = obstacle_distance(world, p, t);
      if (c < min_clearance) min_clearance = c, t_min = t;
      min_z = std::min(min_z, p.z() - world.ground_height());
      max_speed = std::max(max_speed, traj.velocity(t).norm());
      const double yaw_rate = t + dt <= traj.duration() ? std::abs(wrap(traj.yaw(t + dt) - traj.yaw(t))) / dt : 0.0;
      if (yaw_rate > max_yaw_rate) max_yaw_rate = yaw_rate, t_yaw = t;
    }
    EXPECT_GT(min_clearance, 0.5) << path << " closest approach at t=" << t_min;
    EXPECT_GT(min_z, 0.5) << path;
    EXPECT_LE(max_speed, 2.2) << path;
    EXPECT_LE(max_yaw_rate, 1.2) << path << " (rad/s) at t=" << t_yaw;
    std::printf("%-14s %6.1f s %6.1f m  clearance %.2f m (t=%.1f)  max %.2f m/s  max yaw rate %.0f deg/s (t=%.1f)\n",
                name.c_str(), traj.duration(), traj.length(), min_clearance, t_min, max_speed,
                max_yaw_rate * 180 / M_PI, t_yaw);
  }
}

}  // namespace
