#include <gtest/gtest.h>

#include <random>

#include "kestrel/dstar_planner/search.h"
#include "kestrel/dstar_planner/smoothing.h"
#include "test_util.h"

namespace kp = kestrel::planning;
using kp::Index3;

TEST(Smoothing, CatmullRomInterpolatesWaypoints) {
  const Eigen::Vector3d p0(0, 0, 0), p1(1, 0, 0), p2(2, 1, 0), p3(3, 1, 1);
  EXPECT_TRUE(kp::catmull_rom(p0, p1, p2, p3, 0.0).isApprox(p1, 1e-12));
  EXPECT_TRUE(kp::catmull_rom(p0, p1, p2, p3, 1.0).isApprox(p2, 1e-12));
  // Collinear, evenly spaced points: the curve stays on the line.
  const Eigen::Vector3d m = kp::catmull_rom({0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}, 0.5);
  EXPECT_NEAR(m.y(), 0, 1e-12);
  EXPECT_NEAR(m.x(), 1.5, 1e-9);
}

TEST(Smoothing, SegmentClearSeesThinObstacles) {
  kp::GridOptions o;
  o.map_resolution = o.resolution = 0.2;
  o.safety_radius = 0.0;
  kp::PlanningGrid g(o);
  g.grow_to_include(kp::CellBox{{0, 0, 0}, {10, 10, 3}});
  g.apply_changes({{{5, 5, 1}, 1.f}});
  EXPECT_FALSE(kp::segment_clear(g, g.center({0, 5, 1}), g.center({9, 5, 1})));
  EXPECT_FALSE(kp::segment_clear(g, g.center({1, 1, 1}), g.center({8, 8, 1})));  // through the diagonal
  EXPECT_TRUE(kp::segment_clear(g, g.center({0, 6, 1}), g.center({9, 6, 1})));
  // Passing exactly through a corner of the occupied cell [1.0,1.2)^2 counts as touching it.
  EXPECT_FALSE(kp::segment_clear(g, Eigen::Vector3d(0.9, 1.1, 0.3), Eigen::Vector3d(1.1, 0.9, 0.3)));
  EXPECT_FALSE(kp::segment_clear(g, g.center({0, 0, 0}), Eigen::Vector3d(-5, 0, 0)));  // leaves the grid
}

// Random worlds: the smoothed path keeps the clearance everywhere (every sample and every piece
// between samples lies in unblocked cells), starts and ends at the grid path's ends, and is not
// longer than the grid path.
TEST(Smoothing, SmoothedPathKeepsClearance) {
  int checked = 0, fallbacks = 0;
  for (uint32_t seed = 1; seed <= 60; ++seed) {
    std::mt19937 rng(seed);
    kp::GridOptions o;
    o.map_resolution = o.resolution = 0.2;
    o.safety_radius = 0.4;
    kp::PlanningGrid g(o);
    g.grow_to_include(kp::CellBox{{0, 0, 0}, {40, 40, 6}});
    std::vector<kp::CellChange> ch;
    for (int k = 0; k < 25; ++k) {  // pillars
      const int x = int(rng() % 34) + 3, y = int(rng() % 34) + 3;
      for (int z = 0; z < 6; ++z) ch.push_back({{x, y, z}, 1.f});
    }
    g.apply_changes(ch);
    kp::SearchOptions so;
    kp::AStar a(g, so);
    const Index3 s{1, 1, 2}, t{38, 38, 3};
    if (g.blocked(g.id(s)) || g.blocked(g.id(t))) continue;
    const auto r = a.search(s, t);
    if (r.status != kp::SearchStatus::kFound) continue;
    const kp::SmoothedPath sp = kp::smooth_path(g, r.path, {true, true, 0.05});
    ASSERT_FALSE(sp.smoothed.empty());
    EXPECT_TRUE(sp.smoothed.front().isApprox(g.center(s)));
    EXPECT_TRUE(sp.smoothed.back().isApprox(g.center(t)));
    for (size_t i = 0; i < sp.smoothed.size(); ++i) {
      const Index3 c = g.cell_of(sp.smoothed[i]);
      ASSERT_TRUE(g.contains(c));
      ASSERT_FALSE(g.blocked(g.id(c))) << "sample " << i << " violates clearance";
      if (i % 8 == 0) {  // and against the brute-force definition of clearance
        ASSERT_FALSE(kp::testing::brute_force_blocked(g, c)) << "sample " << i;
      }
      if (i > 0) {
        ASSERT_TRUE(kp::segment_clear(g, sp.smoothed[i - 1], sp.smoothed[i]));
      }
    }
    for (size_t i = 1; i < sp.pruned.size(); ++i) ASSERT_TRUE(kp::segment_clear(g, sp.pruned[i - 1], sp.pruned[i]));
    EXPECT_LE(kp::polyline_length(sp.pruned), kp::polyline_length(sp.raw) + 1e-9);
    EXPECT_LT(sp.pruned.size(), sp.raw.size());
    fallbacks += sp.fallback_segments;
    ++checked;
  }
  EXPECT_GT(checked, 30);
  RecordProperty("fallback_segments", fallbacks);
}

// A spline piece that would swing into an obstacle falls back to the straight segment.
TEST(Smoothing, FallsBackWhenTheSplineWouldCutIntoAnObstacle) {
  kp::GridOptions o;
  o.map_resolution = o.resolution = 0.2;
  o.safety_radius = 0.0;
  o.grow_margin_cells = 0;  // the grid is exactly the 30 x 30 x 1 world
  kp::PlanningGrid g(o);
  g.grow_to_include(kp::CellBox{{0, 0, 0}, {30, 30, 1}});
  // An L-shaped corridor one cell wide: free only along y = 0 (x = 0..20) and x = 20 (y = 0..20).
  std::vector<kp::CellChange> ch;
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 30; ++x) {
      const bool free = (y == 0 && x <= 20) || (x == 20 && y <= 20);
      if (!free) ch.push_back({{x, y, 0}, 1.f});
    }
  g.apply_changes(ch);
  kp::SearchOptions so;
  kp::AStar a(g, so);
  const auto r = a.search({0, 0, 0}, {20, 20, 0});
  ASSERT_EQ(r.status, kp::SearchStatus::kFound);
  const kp::SmoothedPath sp = kp::smooth_path(g, r.path, {true, true, 0.05});
  EXPECT_GE(sp.fallback_segments, 1);
  for (size_t i = 1; i < sp.smoothed.size(); ++i) ASSERT_TRUE(kp::segment_clear(g, sp.smoothed[i - 1], sp.smoothed[i]));
}
