// Kestrel's fast insertion must give exactly OctoMap's insertPointCloud tree (leaf by leaf,
// bit-identical log-odds, identical inner nodes via the full serialisation).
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

TEST(FastIntegrator, RandomCloudsMatchOctoMapLeafByLeaf) {
  std::mt19937 rng(42);
  auto reference = make_tree();
  auto fast = make_tree();
  auto scalar = make_tree();
  FastIntegrator integrator(exact_options(7.0, 2));
  FastIntegrator scalar_integrator(exact_options(7.0, 1, /*scalar=*/true));
  for (int frame = 0; frame < 5; ++frame) {
    // Revisit a few origins so free space saturates at the clamp, gets pruned and is re-expanded.
    const octomap::point3d origin(static_cast<float>(0.37 * (frame % 4) + 0.013),
                                  static_cast<float>(-0.21 * (frame % 3) + 0.007), static_cast<float>(1.1 + 0.05 * frame));
    const auto pts = random_cloud(rng, origin, 3000, 7.0);
    octomap::Pointcloud cloud;
    for (const auto& p : pts) cloud.push_back(p);
    reference->insertPointCloud(cloud, origin, 7.0, false, false);
    const auto stats = integrator.insert(*fast, pts, origin);
    scalar_integrator.insert(*scalar, pts, origin);
    EXPECT_EQ(stats.overflow_keys, 0u);
    std::string why;
    ASSERT_TRUE(trees_identical(*reference, *fast, &why)) << "frame " << frame << ": " << why;
    ASSERT_TRUE(trees_identical(*reference, *scalar, &why)) << "scalar kernel, frame " << frame << ": " << why;
  }
  EXPECT_GT(reference->getNumLeafNodes(), 1000u);
  // Pruned nodes exist, so pruning/expansion paths were exercised.
  size_t pruned = 0;
  for (const auto& l : collect_leaves(*fast)) pruned += l.depth < 16;
  EXPECT_GT(pruned, 0u);
}

TEST(FastIntegrator, OtherResolutionUnlimitedRangeSingleThread) {
  std::mt19937 rng(7);
  auto reference = make_tree(0.05);
  auto fast = make_tree(0.05);
  FastIntegrator integrator(exact_options(-1.0, 1));
  for (int frame = 0; frame < 3; ++frame) {
    const octomap::point3d origin(-0.3f * frame, 0.1f, 0.5f);
    const auto pts = random_cloud(rng, origin, 2000, 4.0);
    octomap::Pointcloud cloud;
    for (const auto& p : pts) cloud.push_back(p);
    reference->insertPointCloud(cloud, origin, -1.0, false, false);
    integrator.insert(*fast, pts, origin);
    std::string why;
    ASSERT_TRUE(trees_identical(*reference, *fast, &why)) << why;
  }
}

}  // namespace
}  // namespace kestrel::octomap_mapper
