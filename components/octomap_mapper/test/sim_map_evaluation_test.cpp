// Closed-loop map evaluation on the shipped moving_people world (a 3 s clip, so the executable stays
// under a minute): rendered stereo -> SGM -> mapper, scored against the simulator.
#include <gtest/gtest.h>

#include "kestrel/octomap_mapper/sim_map_evaluation.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::octomap_mapper {
namespace {

SimMapEvalOptions clip_options() {
  SimMapEvalOptions o;
  o.rate_hz = 5.0;
  o.max_duration_s = 3.0;  // VGA (at QVGA the 4-pixel free-ray grid is too coarse for 0.1 m voxels)
  return o;
}

void print(const SimMapEvalResult& r) {
  const ClearingStats& c = r.clearing;
  std::printf("%s: %zu frames, precision %.3f (%zu/%zu), recall %.3f (%zu/%zu); person voxels %zu, checked %zu, "
              "cleared %zu (max %d updates), not cleared %zu (max %d), textureless %zu/%zu (max %d), re-hit %zu\n",
              r.world.c_str(), r.frames, r.precision, r.true_positive, r.map_occupied, r.recall, r.recalled,
              r.gt_surface_voxels, c.person_voxels, c.checked, c.cleared, c.max_updates_to_clear, c.not_cleared,
              c.max_pending_updates, c.textureless_cleared, c.textureless_checked, c.textureless_max_updates, c.rehit);
}

TEST(SimMapEvaluation, MovingPeopleAreClearedWithinTwoUpdatesAndStaticSurfacesAreRecalled) {
  const sim::World world = sim::World::load(sim::resolve_world_path("moving_people"));
  const SimMapEvalResult r = evaluate_sim_map(world, clip_options());
  print(r);
  EXPECT_EQ(r.frames, 16u);
  ASSERT_GT(r.clearing.person_voxels, 20u) << "stereo should see the people";
  ASSERT_GT(r.clearing.checked, 10u);
  EXPECT_GT(r.clearing.textureless_checked, 0u) << "some person voxels must lie in front of the textureless wall";
  EXPECT_LE(r.clearing.max_updates_to_clear, 2);
  EXPECT_LE(r.clearing.max_pending_updates, 2) << "a person voxel stayed occupied for 3+ clear-view updates";
  EXPECT_LE(r.clearing.textureless_max_updates, 2);
  EXPECT_GT(r.recall, 0.9);
  EXPECT_GT(r.precision, 0.8);
}

TEST(SimMapEvaluation, PlainOctomapRulesLeavePersonVoxelsOccupiedLonger) {
  // The clearing metric must be able to fail: without dynamic clearing, voxels hit several times
  // by a person need more than two misses (OctoMap: +0.85 per hit, -0.41 per miss).
  const sim::World world = sim::World::load(sim::resolve_world_path("moving_people"));
  SimMapEvalOptions o = clip_options();
  o.mapper.dynamic_clear_log_odds = 0.0;
  o.max_duration_s = 2.0;
  const SimMapEvalResult r = evaluate_sim_map(world, o);
  print(r);
  EXPECT_GT(std::max(r.clearing.max_updates_to_clear, r.clearing.max_pending_updates), 2);
}

TEST(SimMapEvaluation, StaticOccupancyIgnoresPeopleAndSeesTheGround) {
  const sim::World world = sim::World::load(sim::resolve_world_path("moving_people"));
  EXPECT_TRUE(static_occupied(world, Eigen::Vector3d(9.0, 2.5, 1.0)));   // inside plain_wall
  EXPECT_TRUE(static_occupied(world, Eigen::Vector3d(3.0, 0.0, -0.05))); // below the ground
  EXPECT_FALSE(static_occupied(world, Eigen::Vector3d(3.0, 0.0, 1.0)));
  const Eigen::Vector2d a = world.people()[0].position(0.0);
  EXPECT_TRUE(world.occupied(Eigen::Vector3d(a.x(), a.y(), 1.0), 0.0));
  EXPECT_FALSE(static_occupied(world, Eigen::Vector3d(a.x(), a.y(), 1.0)));
}

TEST(SimMapEvaluation, RejectsBadOptions) {
  const sim::World world = sim::World::load(sim::resolve_world_path("moving_people"));
  SimMapEvalOptions o = clip_options();
  o.rate_hz = 0.0;
  EXPECT_THROW(evaluate_sim_map(world, o), std::invalid_argument);
  o = clip_options();
  o.width = 8;
  EXPECT_THROW(evaluate_sim_map(world, o), std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::octomap_mapper
