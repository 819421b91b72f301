#include <gtest/gtest.h>

#include <algorithm>
#include <deque>
#include <string>

#include "kestrel/stereo_sim/world.h"

using namespace kestrel::sim;
using Eigen::Vector3d;

namespace {

/// Distance to the nearest obstacle ignoring the ground plane (what the 1.4 m clearance
/// rule is about: the vehicle takes off from the ground).
double obstacle_distance(const World& w, const Vector3d& p, double t = 0.0) {
  double d = 1e9;
  for (const Primitive& prim : w.primitives_at(t)) d = std::min(d, signed_distance(prim, p));
  return d;
}

/// 26-connected flood fill on a grid of `step` metres over the world bounds: is `goal`
/// reachable from `start` through cells with >= clearance to every obstacle (z >= 0.5 m)?
bool reachable(const World& w, const Vector3d& start, const Vector3d& goal, double clearance, double step) {
  const Eigen::AlignedBox3d b = w.bounds();
  const Vector3d lo = b.min() - Vector3d(3, 3, 0), hi = b.max() + Vector3d(3, 3, 3);
  const Eigen::Vector3i n = ((hi - lo) / step).cast<int>() + Eigen::Vector3i::Ones();
  const auto index = [&](const Eigen::Vector3i& c) { return (static_cast<size_t>(c.z()) * n.y() + c.y()) * n.x() + c.x(); };
  const auto cell = [&](const Vector3d& p) { return Eigen::Vector3i(((p - lo) / step).array().round().cast<int>()); };
  std::vector<char> seen(static_cast<size_t>(n.x()) * n.y() * n.z(), 0);
  std::deque<Eigen::Vector3i> queue{cell(start)};
  const Eigen::Vector3i target = cell(goal);
  seen[index(queue.front())] = 1;
  while (!queue.empty()) {
    const Eigen::Vector3i c = queue.front();
    queue.pop_front();
    if ((c - target).cwiseAbs().maxCoeff() <= 1) return true;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const Eigen::Vector3i m = c + Eigen::Vector3i(dx, dy, dz);
          if ((m.array() < 0).any() || (m.array() >= n.array()).any() || seen[index(m)]) continue;
          seen[index(m)] = 1;
          const Vector3d p = lo + m.cast<double>() * step;
          if (p.z() < 0.5 || obstacle_distance(w, p) < clearance) continue;
          queue.push_back(m);
        }
  }
  return false;
}

}  // namespace

TEST(ShippedWorlds, AllLoadWithTheirTrajectories) {
  const std::vector<std::string> names = shipped_worlds();
  for (const char* required :
       {"experiment1", "experiment2", "four_trees", "iron_tank", "moving_people", "urban_canyon", "loop_course"})
    EXPECT_NE(std::find(names.begin(), names.end(), required), names.end()) << required;
  for (const std::string& name : names) {
    const World w = World::load(resolve_world_path(name));
    EXPECT_GE(w.trajectory().waypoints.size(), 2u) << name;
    EXPECT_GT(w.static_primitives().size(), 0u) << name;
    // The suggested start and goal are free.
    EXPECT_FALSE(w.occupied(w.start())) << name;
    EXPECT_FALSE(w.occupied(w.goal())) << name;
    const ScriptedTrajectory traj(w.trajectory());
    for (double t = 0; t < traj.duration(); t += 0.25)
      EXPECT_GT(obstacle_distance(w, traj.position(t), t), 0.3) << name << " trajectory collides at t=" << t;
  }
}

TEST(ShippedWorlds, ThesisGoalsReachableWithClearance) {
  for (const char* name : {"experiment1", "experiment2"}) {
    const World w = World::load(resolve_world_path(name));
    EXPECT_GE(obstacle_distance(w, w.goal()), 1.4) << name;
    EXPECT_TRUE(reachable(w, w.start(), w.goal(), 1.4, 0.5)) << name;
  }
  const World e1 = World::load(resolve_world_path("experiment1"));
  EXPECT_TRUE(e1.start().isApprox(Vector3d(1, 1, 0.5)));
  EXPECT_TRUE(e1.goal().isApprox(Vector3d(19, 9, 5.5)));
  const World e2 = World::load(resolve_world_path("experiment2"));
  EXPECT_TRUE(e2.goal().isApprox(Vector3d(17, 9, 6.5)));
}

TEST(ShippedWorlds, UrbanCanyonGapAndLoopLength) {
  const World canyon = World::load(resolve_world_path("urban_canyon"));
  EXPECT_TRUE(reachable(canyon, canyon.start(), canyon.goal(), 1.4, 0.5));
  // The narrow gap is blocked for a 2.0 m clearance vehicle but not for 1.4 m (>= 3.5 m wide).
  EXPECT_FALSE(reachable(canyon, canyon.start(), canyon.goal(), 2.2, 0.5));
  const World loop = World::load(resolve_world_path("loop_course"));
  ASSERT_TRUE(loop.trajectory().loop);
  EXPECT_GE(ScriptedTrajectory(loop.trajectory()).length(), 150.0);
  const World people = World::load(resolve_world_path("moving_people"));
  EXPECT_EQ(people.people().size(), 2u);
  bool textureless = false;
  for (const Primitive& p : people.static_primitives())
    textureless |= people.materials()[p.material].pattern == TexturePattern::kUniform;
  EXPECT_TRUE(textureless);
}
