// Issue-7 acceptance on the whole moving_people trajectory (51 map updates at 5 Hz): static recall
// >= 0.90 while every person voxel clears within 2 clear-view updates, incl. in front of the
// textureless wall. Long (renders and matches 2 x 51 VGA frames): LABELS long.
#include <gtest/gtest.h>

#include "kestrel/octomap_mapper/sim_map_evaluation.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::octomap_mapper {
namespace {

SimMapEvalResult run(int free_ray_window_px, int dynamic_clear_max_hits) {
  const sim::World world = sim::World::load(sim::resolve_world_path("moving_people"));
  SimMapEvalOptions o;
  o.rate_hz = 5.0;
  o.depth.cloud.free_ray_window_px = free_ray_window_px;
  o.mapper.dynamic_clear_max_hits = dynamic_clear_max_hits;
  const SimMapEvalResult r = evaluate_sim_map(world, o);
  const ClearingStats& c = r.clearing;
  std::printf("window %d px, max_hits %d: precision %.3f, recall %.3f (textured %.3f); "
              "person voxels checked %zu, cleared %zu (max %d updates), still occupied %zu (max %d), "
              "textureless %zu/%zu (max %d)\n",
              free_ray_window_px, dynamic_clear_max_hits, r.precision, r.recall, r.recall_textured, c.checked,
              c.cleared, c.max_updates_to_clear, c.not_cleared, c.max_pending_updates, c.textureless_cleared,
              c.textureless_checked, c.textureless_max_updates);
  return r;
}

TEST(SimMapEvaluationLong, BoundedNoReturnRaysKeepSurfacesAndStillClearPeople) {
  const SimMapEvalResult r =
      run(stereo::PointCloudOptions().free_ray_window_px, MapperOptions().dynamic_clear_max_hits);
  EXPECT_EQ(r.frames, 51u);
  EXPECT_GE(r.recall, 0.90);
  EXPECT_GT(r.precision, 0.9);
  ASSERT_GT(r.clearing.checked, 1000u);
  ASSERT_GT(r.clearing.textureless_checked, 500u) << "person A must be seen in front of the textureless wall";
  EXPECT_LE(r.clearing.max_updates_to_clear, 2);
  EXPECT_LE(r.clearing.max_pending_updates, 2);
  EXPECT_LE(r.clearing.textureless_max_updates, 2);
  // The metric can fail: with every no-return ray free to max range (window 0) and the boosted
  // miss on every occupied voxel (max_hits 0, before the hit memory) surfaces are carved. (The hit
  // memory alone already protects most of them: window 0 with it measured recall 0.898.)
  const SimMapEvalResult old_model = run(0, 0);
  EXPECT_LT(old_model.recall, 0.90);
  EXPECT_LT(old_model.recall, r.recall - 0.05);
}

}  // namespace
}  // namespace kestrel::octomap_mapper
