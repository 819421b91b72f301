// Fast insertion on stereo-like frames with free rays, change records, dynamic clearing.
#include "kestrel/octomap_mapper/fast_integrator.h"

#include <gtest/gtest.h>

#include <random>

#include "test_util.h"

namespace kestrel::octomap_mapper {
namespace {

using testing::frame_in_map;
using testing::make_tree;
using testing::octomap_insert;
using testing::random_cloud;

IntegratorOptions exact_options(double max_range, int threads, bool scalar = false) {
  IntegratorOptions o;
  o.force_scalar = scalar;
  o.max_range = max_range;
  o.threads = threads;
  o.dynamic_clear_log_odds = 0.0f;
  return o;
}

TEST(FastIntegrator, StereoLikeFramesWithFreeRaysMatchOctoMap) {
  const SyntheticScene scene = SyntheticScene::room();
  PinholeCamera cam;
  cam.stride = 2;  // 320x240 rays per frame keeps OctoMap's reference fast enough for a unit test
  cam.disparity_sigma = 0.3;
  auto reference = make_tree();
  auto fast = make_tree();
  auto scalar = make_tree();
  FastIntegrator integrator(exact_options(7.0, 2));
  FastIntegrator scalar_integrator(exact_options(7.0, 2, /*scalar=*/true));
  const auto poses = testing::room_trajectory(5);
  size_t free_rays = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    const auto f = frame_in_map(scene.render(cam, poses[i], 7 + static_cast<uint32_t>(i)), poses[i], 7.0);
    free_rays += f.free_ends.size();
    octomap_insert(*reference, f, 7.0);
    const auto stats = integrator.insert(*fast, f.points, f.origin, f.free_ends);
    EXPECT_STREQ(scalar_integrator.insert(*scalar, f.points, f.origin, f.free_ends).kernel, "scalar");
    if (i == 0) std::printf("ray kernel: %s\n", stats.kernel);
    std::string why;
    ASSERT_TRUE(trees_identical(*reference, *fast, &why)) << "frame " << i << ": " << why;
    ASSERT_TRUE(trees_identical(*reference, *scalar, &why)) << "scalar kernel, frame " << i << ": " << why;
  }
  EXPECT_GT(free_rays, 1000u);  // the textureless wall and far pixels gave free rays
}

/// OctoMap's computeUpdate rules spelled out with its own ray traversal, extended by free-only rays
/// that end within range (no-return pixels bounded by their neighbours' depth).
void reference_insert(octomap::OcTree& tree, const std::vector<octomap::point3d>& points,
                      const std::vector<octomap::point3d>& bounded_free_ends, const octomap::point3d& origin,
                      double max_range) {
  octomap::KeySet free, occupied;
  octomap::KeyRay ray;
  auto trace = [&](const octomap::point3d& end) {
    if (tree.computeRayKeys(origin, end, ray)) free.insert(ray.begin(), ray.end());
  };
  for (const auto& p : points) {
    if ((p - origin).norm() <= max_range) {
      trace(p);
      octomap::OcTreeKey k;
      if (tree.coordToKeyChecked(p, k)) occupied.insert(k);
    } else {
      trace(origin + (p - origin).normalized() * static_cast<float>(max_range));
    }
  }
  for (const auto& e : bounded_free_ends) trace(e);
  for (const auto& k : free)
    if (!occupied.count(k)) tree.updateNode(k, false, false);
  for (const auto& k : occupied) tree.updateNode(k, true, false);
}

TEST(FastIntegrator, FreeEndsWithinRangeClearUpToTheirEndVoxel) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto fast = make_tree();
  auto scalar = make_tree();
  auto reference = make_tree();
  auto octomap_only = make_tree();
  FastIntegrator integrator(exact_options(7.0, 2));
  FastIntegrator scalar_integrator(exact_options(7.0, 1, /*scalar=*/true));
  for (int frame = 0; frame < 4; ++frame) {
    const octomap::point3d origin(0.3f * frame, 0.1f * frame, 1.0f);
    const auto pts = random_cloud(rng, origin, 4000, 7.0);
    // Bounded no-return rays: half stop in front of the x = +4 wall, half would cross it (their
    // voxels there stay occupied: occupied wins within a frame).
    std::vector<octomap::point3d> bounded;
    for (int i = 0; i < 3000; ++i) {
      const Eigen::Vector3d d = Eigen::Vector3d(1.0, u(rng) * 0.7, u(rng) * 0.35).normalized();
      const double r = i % 2 ? 3.6 + 0.3 * u(rng) : 4.5 + 2.0 * (u(rng) + 1.0) * 0.5;
      bounded.push_back(origin + testing::to_point(d * std::min(r, 6.9)));
    }
    if (frame == 0) {  // the reference itself equals insertPointCloud when there are no bounded rays
      auto plain = make_tree();
      reference_insert(*plain, pts, {}, origin, 7.0);
      octomap::Pointcloud cloud;
      for (const auto& p : pts) cloud.push_back(p);
      octomap_only->insertPointCloud(cloud, origin, 7.0, false, false);
      std::string why;
      ASSERT_TRUE(trees_identical(*octomap_only, *plain, &why)) << why;
    }
    reference_insert(*reference, pts, bounded, origin, 7.0);
    integrator.insert(*fast, pts, origin, bounded);
    scalar_integrator.insert(*scalar, pts, origin, bounded);
    std::string why;
    ASSERT_TRUE(trees_identical(*reference, *fast, &why)) << "frame " << frame << ": " << why;
    ASSERT_TRUE(trees_identical(*reference, *scalar, &why)) << "scalar, frame " << frame << ": " << why;
  }
  // The end voxel of a bounded ray is not touched: a lone ray into unknown space leaves it unknown.
  auto lone = make_tree();
  const octomap::point3d o(0.05f, 0.05f, 0.05f), end(2.05f, 0.05f, 0.05f);
  integrator.insert(*lone, {}, o, {end});
  EXPECT_EQ(lone->search(end), nullptr);
  ASSERT_NE(lone->search(octomap::point3d(1.95f, 0.05f, 0.05f)), nullptr);
  EXPECT_FALSE(lone->isNodeOccupied(lone->search(octomap::point3d(1.95f, 0.05f, 0.05f))));
  EXPECT_EQ(lone->search(octomap::point3d(2.15f, 0.05f, 0.05f)), nullptr);
}

TEST(FastIntegrator, ChangedRecordsReproduceTheTree) {
  std::mt19937 rng(3);
  auto fast = make_tree();
  auto replica = make_tree();
  FastIntegrator integrator(exact_options(7.0, 2));
  size_t pruned_records = 0;
  for (int frame = 0; frame < 8; ++frame) {
    const octomap::point3d origin(0.2f * (frame % 2), 0.0f, 1.0f);
    const auto pts = random_cloud(rng, origin, 5000, 7.0);
    std::vector<LeafRecord> changed;
    integrator.insert(*fast, pts, origin, {}, &changed);
    for (const auto& r : changed) pruned_records += r.depth < 16;
    apply_leaf_records(*replica, changed);
    std::string why;
    ASSERT_TRUE(trees_identical(*fast, *replica, &why)) << "frame " << frame << ": " << why;
  }
  EXPECT_GT(pruned_records, 0u);  // pruned parents travelled as depth < 16 records
}

TEST(FastIntegrator, DynamicClearingDiffersOnlyWhenEnabled) {
  // A wall seen many times, then the same rays pass through it (wall gone): with dynamic clearing the
  // wall voxels are free after 2 frames; with plain OctoMap rules they stay occupied.
  std::vector<octomap::point3d> wall;
  for (int y = -10; y <= 10; ++y)
    for (int z = -5; z <= 5; ++z) {
      wall.emplace_back(3.0f, 0.1f * y + 0.05f, 1.0f + 0.1f * z + 0.05f);
    }
  const octomap::point3d origin(0.05f, 0.05f, 1.05f);
  IntegratorOptions dyn = exact_options(7.0, 1);
  dyn.dynamic_clear_log_odds = -2.0f;
  for (bool dynamic : {false, true}) {
    auto tree = make_tree();
    FastIntegrator integrator(dynamic ? dyn : exact_options(7.0, 1));
    for (int i = 0; i < 10; ++i) integrator.insert(*tree, wall, origin);
    ASSERT_TRUE(tree->isNodeOccupied(tree->search(wall[60])));
    // Wall removed: rays through the former wall positions now end far away.
    std::vector<octomap::point3d> through;
    for (const auto& p : wall) through.push_back(origin + (p - origin) * 10.0f);
    for (int i = 0; i < 2; ++i) integrator.insert(*tree, {}, origin, through);
    size_t still = 0;
    for (const auto& p : wall) still += tree->isNodeOccupied(tree->search(p));
    if (dynamic)
      EXPECT_EQ(still, 0u);
    else
      EXPECT_GT(still, wall.size() / 2);
  }
}

TEST(FastIntegrator, CoreRadiusLimitsDynamicClearingToCentreCrossings) {
  // One voxel saturated as occupied, then free rays that only clip it 0.064 m (0.64 edges) off its
  // centre, then free rays through its centre. With a core radius of 0.5 edges the clipping rays only
  // give the plain miss (the voxel survives 2 of them), the centre rays still clear it in 2 frames;
  // with radius 0 (the original rule) clipping rays clear it too.
  const octomap::point3d voxel(3.05f, 0.05f, 1.05f);
  const octomap::point3d centre_origin(0.05f, 0.05f, 1.05f);
  const octomap::point3d clip_origin(0.05f, 0.095f, 1.095f);  // same origin voxel, offset diagonally
  const octomap::point3d far(10.0f, 0.0f, 0.0f);                // beyond max range: free rays only
  for (double radius : {0.0, 0.5}) {
    IntegratorOptions o = exact_options(7.0, 1);
    o.dynamic_clear_log_odds = -2.0f;
    o.dynamic_clear_core_radius = radius;
    FastIntegrator integrator(o);
    auto tree = make_tree();
    for (int i = 0; i < 10; ++i) integrator.insert(*tree, {voxel}, centre_origin);
    ASSERT_TRUE(tree->isNodeOccupied(tree->search(voxel)));
    for (int i = 0; i < 2; ++i) integrator.insert(*tree, {}, clip_origin, {clip_origin + far});
    ASSERT_NE(tree->search(voxel), nullptr);
    if (radius > 0.0) {
      EXPECT_TRUE(tree->isNodeOccupied(tree->search(voxel))) << "clipping rays must not strongly clear";
      for (int i = 0; i < 2; ++i) integrator.insert(*tree, {}, centre_origin, {centre_origin + far});
    }
    EXPECT_FALSE(tree->isNodeOccupied(tree->search(voxel))) << "radius " << radius;
  }
}

TEST(FastIntegrator, HitMemoryBoostsOnlyYoungVoxelsAndKeepsOftenHitVoxelsWithinOneMissOfOccupied) {
  // One voxel on the ray axis; "hit" frames end a ray in it, "free" frames pass a ray through it.
  const octomap::point3d origin(0.05f, 0.05f, 1.05f);
  const octomap::point3d voxel(3.05f, 0.05f, 1.05f);
  const octomap::point3d far(10.05f, 0.05f, 1.05f);  // beyond max range: free to 7 m only
  const float miss = static_cast<float>(octomap::logodds(0.4));
  const float clamp_min = static_cast<float>(octomap::logodds(0.1192));
  for (int max_hits : {0, 16}) {
    IntegratorOptions o = exact_options(7.0, 1);
    o.dynamic_clear_log_odds = -2.0f;
    o.dynamic_clear_max_hits = max_hits;
    FastIntegrator integrator(o);
    auto run = [&](int hits, int frees, octomap::OcTree& tree, HitHistory& history) {
      for (int i = 0; i < hits; ++i) integrator.insert(tree, {voxel}, origin, {}, nullptr, &history);
      for (int i = 0; i < frees; ++i) integrator.insert(tree, {}, origin, {far}, nullptr, &history);
      return tree.search(voxel)->getLogOdds();
    };
    const uint64_t code = morton_code(make_tree()->coordToKey(voxel));
    // Young (3 hit updates, like a person walking past): 2 free frames clear it under both rules.
    {
      auto tree = make_tree();
      HitHistory history;
      EXPECT_LE(run(3, 2, *tree, history), 0.0f) << "max_hits " << max_hits;
      EXPECT_EQ(history.count(code), max_hits > 0 ? 3u : 0u);
      // Hit in fewer than dynamic_clear_floor_hits (4) updates: no floor, OctoMap's clamp.
      EXPECT_FLOAT_EQ(run(0, 30, *tree, history), clamp_min);
    }
    // Old (20 hit updates, a structure seen over time): the new rule gives half plain misses.
    {
      auto tree = make_tree();
      HitHistory history;
      const float after_two = run(20, 2, *tree, history);
      if (max_hits > 0)
        EXPECT_GT(after_two, 3.0f);  // half misses: 3.47 - 2 x 0.2 (full plain misses: 2.66)
      else
        EXPECT_LE(after_two, 0.0f);
      // Seen through for a long time: free, but with a hit record never freer than one miss, so
      // the next hit makes it occupied again. Without the rule it sinks to clamping_min.
      const float long_free = run(0, 30, *tree, history);
      EXPECT_FLOAT_EQ(long_free, max_hits > 0 ? miss : clamp_min);
      const float rehit = run(1, 0, *tree, history);
      EXPECT_EQ(rehit > 0.0f, max_hits > 0) << "max_hits " << max_hits << ": " << rehit;
    }
    // A voxel never hit keeps OctoMap's clamp whatever the rule (free space stays firmly free).
    {
      auto tree = make_tree();
      HitHistory history;
      EXPECT_FLOAT_EQ(run(0, 30, *tree, history), clamp_min);
    }
  }
}

TEST(FastIntegrator, ConfidentHitsScaleTheMissOfOftenHitVoxelsOnly) {
  // dynamic_clear_confident_hits 16: a voxel hit in n > 16 updates gets (half miss) x 16 / n; a
  // voxel hit in a few updates is boosted away as before.
  const octomap::point3d origin(0.05f, 0.05f, 1.05f);
  const octomap::point3d voxel(3.05f, 0.05f, 1.05f);
  const octomap::point3d far(10.05f, 0.05f, 1.05f);
  const float miss = static_cast<float>(octomap::logodds(0.4));
  const float clamp_max = static_cast<float>(octomap::logodds(0.971));
  IntegratorOptions o = exact_options(7.0, 1);
  o.dynamic_clear_log_odds = -2.0f;
  o.dynamic_clear_max_hits = 16;
  o.dynamic_clear_confident_hits = 16;
  FastIntegrator integrator(o);
  auto run = [&](int hits, int frees, octomap::OcTree& tree, HitHistory& history) {
    for (int i = 0; i < hits; ++i) integrator.insert(tree, {voxel}, origin, {}, nullptr, &history);
    for (int i = 0; i < frees; ++i) integrator.insert(tree, {}, origin, {far}, nullptr, &history);
    return tree.search(voxel)->getLogOdds();
  };
  {
    auto tree = make_tree();
    HitHistory history;
    EXPECT_LE(run(3, 2, *tree, history), 0.0f) << "a young voxel is still boosted away in two frames";
  }
  {
    auto tree = make_tree();
    HitHistory history;
    // 64 hit updates: each see-through update takes 0.5 x 0.405 x 16 / 64 = 0.05.
    const float after_twenty = run(64, 20, *tree, history);
    EXPECT_NEAR(after_twenty, clamp_max + 20 * 0.5f * miss * 16.0f / 64.0f, 1e-4f);
    EXPECT_GT(after_twenty, 2.0f) << "20 see-through updates (8 without the scaling) do not erase it";
    // Seen through long enough it still clears, to the same floor.
    EXPECT_FLOAT_EQ(run(0, 200, *tree, history), miss);
  }
  {
    auto tree = make_tree();
    HitHistory history;
    // At 16 hit updates, not above: the plain half miss.
    EXPECT_NEAR(run(16, 2, *tree, history), clamp_max + 2 * 0.5f * miss, 1e-4f);
  }
}

TEST(FastIntegrator, AVoxelHitInAFrameGetsNoMissFromTheSameFrame) {
  // Occupied wins within a frame (OctoMap's computeUpdate): a ray ending in the voxel and another
  // passing through it in the same frame give exactly one hit, with or without dynamic clearing.
  const octomap::point3d origin(0.05f, 0.05f, 1.05f);
  const octomap::point3d voxel(3.05f, 0.05f, 1.05f);
  const octomap::point3d behind(5.05f, 0.05f, 1.05f);
  for (float boost : {0.0f, -2.0f}) {
    IntegratorOptions o = exact_options(7.0, 1);
    o.dynamic_clear_log_odds = boost;
    o.dynamic_clear_max_hits = 16;
    FastIntegrator integrator(o);
    auto tree = make_tree();
    HitHistory history;
    for (int i = 0; i < 3; ++i) integrator.insert(*tree, {voxel, behind}, origin, {behind}, nullptr, &history);
    EXPECT_FLOAT_EQ(tree->search(voxel)->getLogOdds(), 3.0f * static_cast<float>(octomap::logodds(0.7)));
  }
}

TEST(HitHistory, CountsSaturatesGrowsAndStaysBounded) {
  HitHistory h(3000);
  EXPECT_EQ(h.count(42), 0u);
  for (int i = 0; i < 300; ++i) h.add_hit(42);
  EXPECT_EQ(h.count(42), 255u);
  // Far beyond the initial table: every record survives the rehashing.
  for (uint64_t c = 1000; c < 3999; ++c) h.add_hit(c * 7919, static_cast<unsigned>(c % 5 + 1));
  EXPECT_EQ(h.size(), 3000u);
  EXPECT_EQ(h.dropped(), 0u);
  for (uint64_t c = 1000; c < 3999; ++c) ASSERT_EQ(h.count(c * 7919), c % 5 + 1) << c;
  h.add_hit(1);  // the bound: no new record, counted
  EXPECT_EQ(h.count(1), 0u);
  EXPECT_EQ(h.dropped(), 1u);
  h.add_hit(1000 * 7919);  // existing records still count
  EXPECT_EQ(h.count(1000 * 7919), 2u);
  EXPECT_LE(h.memory_bytes(), 8u * 8192u);
  h.clear();
  EXPECT_EQ(h.size(), 0u);
  EXPECT_EQ(h.count(42), 0u);
}

TEST(FastIntegrator, CoreRadiusIsIgnoredWithoutDynamicClearing) {
  // The standard sensor model must stay identical to OctoMap whatever the core radius.
  std::mt19937 rng(7);
  IntegratorOptions o = exact_options(7.0, 1);
  o.dynamic_clear_core_radius = 0.5;
  o.dynamic_clear_max_hits = 16;  // and so is the hit memory
  FastIntegrator integrator(o);
  auto reference = make_tree();
  auto fast = make_tree();
  HitHistory history;
  const octomap::point3d origin(0.013f, 0.021f, 1.1f);
  const auto pts = random_cloud(rng, origin, 3000, 9.0);
  octomap_insert(*reference, testing::MapFrame{pts, {}, origin}, 7.0);
  integrator.insert(*fast, pts, origin, {}, nullptr, &history);
  EXPECT_EQ(history.size(), 0u);
  std::string why;
  EXPECT_TRUE(trees_identical(*reference, *fast, &why)) << why;
}

}  // namespace
}  // namespace kestrel::octomap_mapper
