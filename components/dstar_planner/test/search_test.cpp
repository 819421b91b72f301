#include <gtest/gtest.h>

#include <random>

#include "kestrel/dstar_planner/search.h"
#include "test_util.h"

namespace kp = kestrel::planning;
using kp::CellChange;
using kp::Index3;
using kp::PlanningGrid;
using kp::SearchStatus;

namespace {

struct CaseConfig {
  bool corner_cutting = false;
  bool lazy = false;
};

void check_path(const PlanningGrid& g, const kp::EdgeModel& edges, const kp::SearchResult& r, const Index3& start,
                const Index3& goal) {
  ASSERT_FALSE(r.path.empty());
  ASSERT_EQ(r.path.front(), start);
  ASSERT_EQ(r.path.back(), goal);
  double sum = 0;
  for (size_t i = 0; i < r.path.size(); ++i) {
    ASSERT_TRUE(g.contains(r.path[i]));
    ASSERT_FALSE(kp::testing::brute_force_blocked(g, r.path[i])) << "path cell within the safety radius";
    if (i == 0) continue;
    const double e = edges.cost_between(r.path[i - 1], r.path[i]);
    ASSERT_TRUE(std::isfinite(e));
    sum += e;
  }
  ASSERT_NEAR(sum, r.cost, 1e-9 * std::max(1.0, r.cost));
}

Index3 random_cell(const PlanningGrid& g, std::mt19937& rng) {
  const auto& b = g.bounds();
  return {b.lo.x + int(rng() % b.size[0]), b.lo.y + int(rng() % b.size[1]), b.lo.z + int(rng() % b.size[2])};
}

template <class Q>
int run_case(uint32_t seed, const CaseConfig& cfg) {
  std::mt19937 rng(seed);
  kp::GridOptions o;
  o.map_resolution = o.resolution = 0.2;
  o.safety_radius = 0.2 * double(rng() % 3);
  o.grow_margin_cells = 1;
  PlanningGrid grid(o);
  const int nx = 6 + int(rng() % 8), ny = 6 + int(rng() % 8), nz = 2 + int(rng() % 4);
  grid.grow_to_include(kp::CellBox{{0, 0, 0}, {nx, ny, nz}});
  std::vector<CellChange> init;
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) {
        const int r = int(rng() % 100);
        if (r < 8) init.push_back({{x, y, z}, 1.f});
        else if (r < 35) init.push_back({{x, y, z}, float(rng() % 51) / 100.f});
      }
  grid.apply_changes(init);
  kp::SearchOptions so;
  so.allow_corner_cutting = cfg.corner_cutting;
  so.cost_scale = (seed % 3 == 0) ? 0.0 : 0.2 * (1 + seed % 4);
  kp::DStarLiteT<Q> dstar(grid, so);
  kp::AStar astar(grid, so);
  kp::EdgeModel edges(grid, so);
  const Index3 goal = random_cell(grid, rng);
  Index3 start = random_cell(grid, rng);
  dstar.set_goal(goal);
  dstar.set_start(start);
  int found = 0;
  std::vector<Index3> changed;
  for (int step = 0; step < 7; ++step) {
    const kp::SearchResult rd = dstar.plan();
    const kp::SearchResult ra = astar.search(start, goal);
    EXPECT_NE(rd.status, SearchStatus::kExpansionLimit);
    EXPECT_EQ(rd.status, ra.status) << "seed " << seed << " step " << step;
    if (rd.status != ra.status) return found;
    if (rd.status == SearchStatus::kFound) {
      ++found;
      EXPECT_NEAR(rd.cost, ra.cost, 1e-9 * std::max(1.0, ra.cost)) << "seed " << seed << " step " << step;
      edges.sync();
      check_path(grid, edges, rd, start, goal);
      check_path(grid, edges, ra, start, goal);
      if (::testing::Test::HasFatalFailure()) return found;
    }
    // Random change: obstacles appear or vanish, costs change, the start moves.
    std::vector<CellChange> ch;
    const int op = int(rng() % 4);
    if (op == 0) {
      Index3 c = rd.path.size() > 2 ? rd.path[1 + rng() % (rd.path.size() - 2)] : random_cell(grid, rng);
      if (rng() % 8 == 0) c = {c.x + int(rng() % 7) - 3 + (rng() % 2 ? nx : -nx / 2), c.y, c.z};  // growth
      for (int k = 0; k < 1 + int(rng() % 3); ++k) ch.push_back({{c.x + int(rng() % 2), c.y + int(rng() % 2), c.z}, 1.f});
    } else if (op == 1) {
      for (int k = 0; k < 6; ++k) ch.push_back({random_cell(grid, rng), 0.f});
    } else if (op == 2) {
      for (int k = 0; k < 6; ++k) ch.push_back({random_cell(grid, rng), float(rng() % 70) / 100.f});
    } else {
      start = rd.path.size() > 1 ? rd.path[std::min<size_t>(rd.path.size() - 1, 1 + rng() % 3)]
                                 : random_cell(grid, rng);
      dstar.set_start(start);
    }
    changed.clear();
    grid.apply_changes(ch, &changed);
    dstar.update_cells(changed);
  }
  return found;
}

}  // namespace

// Property test: >= 1000 random worlds x 7 updates; after every update D* Lite's cost equals the
// A* optimum on the same grid and costs, and no path cell lies within the safety radius.
TEST(DStarLiteProperty, EqualsAStarAfterEveryUpdate) {
  int found = 0, cases = 0;
  for (uint32_t seed = 1; seed <= 1200; ++seed) {
    CaseConfig cfg;
    cfg.corner_cutting = seed % 5 == 0;
    cfg.lazy = seed % 2 == 0;
    found += cfg.lazy ? run_case<kp::LazyHeap>(seed, cfg) : run_case<kp::IndexedBinaryHeap>(seed, cfg);
    ++cases;
    if (HasFailure()) break;
  }
  EXPECT_EQ(cases, 1200);
  EXPECT_GT(found, 3000);  // most plans have a path; the comparison is not vacuous
}

// A grid that grows while D* Lite runs gives the same costs as a grid allocated big enough from
// the start (same final bounds), for D* Lite and A* alike.
TEST(DStarLiteProperty, GrowthEqualsBigFixedGrid) {
  for (uint32_t seed = 1; seed <= 40; ++seed) {
    std::mt19937 rng(seed);
    kp::GridOptions o;
    o.map_resolution = o.resolution = 0.2;
    o.safety_radius = 0.2;
    o.grow_margin_cells = 2;
    PlanningGrid growing(o);
    growing.grow_to_include(kp::CellBox{{0, 0, 0}, {6, 6, 3}});
    kp::SearchOptions so;
    kp::DStarLite dg(growing, so);
    const Index3 goal{5, 5, 1};
    Index3 start{1, 1, 1};
    dg.set_goal(goal);
    dg.set_start(start);
    dg.plan();
    std::vector<std::vector<CellChange>> batches;
    for (int b = 0; b < 6; ++b) {
      std::vector<CellChange> ch;
      for (int k = 0; k < 15; ++k)
        ch.push_back({{int(rng() % (8 + 4 * b)) - 2 * b, int(rng() % (8 + 4 * b)) - 2 * b, int(rng() % (3 + b))},
                      rng() % 3 ? 1.f : 0.2f});
      ch.erase(std::remove_if(ch.begin(), ch.end(), [&](const CellChange& c) {
                 return c.map_index == goal || c.map_index == start;
               }), ch.end());
      std::vector<Index3> changed;
      growing.apply_changes(ch, &changed);
      dg.update_cells(changed);
      dg.plan();
      batches.push_back(ch);
    }
    const kp::SearchResult r_grown = dg.plan();
    kp::GridOptions fo = o;
    fo.grow_margin_cells = 0;
    PlanningGrid fixed(fo);
    fixed.grow_to_include(growing.bounds());
    ASSERT_EQ(fixed.bounds(), growing.bounds());
    for (const auto& ch : batches) fixed.apply_changes(ch);
    ASSERT_EQ(fixed.bounds(), growing.bounds());
    kp::DStarLite df(fixed, so);
    df.set_goal(goal);
    df.set_start(start);
    const kp::SearchResult r_fixed = df.plan();
    kp::AStar af(fixed, so);
    const kp::SearchResult r_astar = af.search(start, goal);
    ASSERT_EQ(r_grown.status, r_fixed.status) << seed;
    ASSERT_EQ(r_grown.status, r_astar.status) << seed;
    if (r_grown.status == SearchStatus::kFound) {
      EXPECT_NEAR(r_grown.cost, r_fixed.cost, 1e-9 * r_fixed.cost);
      EXPECT_NEAR(r_grown.cost, r_astar.cost, 1e-9 * r_astar.cost);
    }
  }
}

TEST(DStarLite, ReplansAfterAWallAppearsAndTheStartMoves) {
  kp::GridOptions o;
  o.map_resolution = o.resolution = 0.2;
  o.safety_radius = 0.4;
  PlanningGrid grid(o);
  grid.grow_to_include(kp::CellBox{{0, 0, 0}, {80, 80, 10}});
  kp::SearchOptions so;
  kp::DStarLite d(grid, so);
  d.set_goal({75, 75, 5});
  d.set_start({4, 4, 5});
  const auto first = d.plan();
  ASSERT_EQ(first.status, SearchStatus::kFound);
  EXPECT_EQ(d.count_invariant_violations(), 0u);
  // A wall appears across the path ahead of the vehicle; the start moves two cells.
  std::vector<CellChange> wall;
  const Index3 mid = first.path[first.path.size() / 4];
  for (int dx = -4; dx <= 4; ++dx)
    for (int z = 0; z < 10; ++z) wall.push_back({{mid.x + dx, mid.y - dx, z}, 1.f});
  std::vector<Index3> changed;
  grid.apply_changes(wall, &changed);
  d.update_cells(changed);
  d.set_start(first.path[2]);
  EXPECT_EQ(d.count_invariant_violations(), 0u);
  const auto second = d.plan();
  EXPECT_EQ(d.count_invariant_violations(), 0u);
  ASSERT_EQ(second.status, SearchStatus::kFound);
  kp::AStar a(grid, so);
  const auto ref = a.search(first.path[2], {75, 75, 5});
  EXPECT_NEAR(second.cost, ref.cost, 1e-9 * ref.cost);
  EXPECT_GT(second.cost, first.cost - 1.0);
  for (const Index3& c : second.path) EXPECT_FALSE(grid.blocked(grid.id(c)));
}

TEST(EdgeModel, CostsFollowEquation59) {
  kp::GridOptions o;
  o.map_resolution = o.resolution = 0.5;
  o.safety_radius = 0.0;
  PlanningGrid grid(o);
  grid.apply_changes({{{0, 0, 0}, 0.2f}, {{1, 1, 1}, 0.4f}, {{3, 3, 3}, 0.f}});
  kp::SearchOptions so;
  so.cost_scale = 2.0;
  kp::EdgeModel e(grid, so);
  // sqrt(3) * 0.5 m + 2.0 * (0.2 + 0.4) / 2
  EXPECT_NEAR(e.cost_between({0, 0, 0}, {1, 1, 1}), std::sqrt(3.0) * 0.5 + 0.6, 1e-6);
  EXPECT_NEAR(e.cost_between({1, 1, 1}, {0, 0, 0}), e.cost_between({0, 0, 0}, {1, 1, 1}), 0);
  EXPECT_TRUE(std::isinf(e.cost_between({0, 0, 0}, {2, 2, 2})));  // not neighbours
  EXPECT_NEAR(e.heuristic({0, 0, 0}, {3, 2, 1}), 0.5 * (std::sqrt(3.0) + std::sqrt(2.0) + 1.0), 1e-8);  // deflated by 1e-9
  // No corner cutting: an occupied cell in the move's box forbids the diagonal.
  grid.apply_changes({{{1, 0, 0}, 1.f}});
  kp::SearchOptions strict;
  kp::EdgeModel es(grid, strict);
  EXPECT_TRUE(std::isinf(es.cost_between({0, 0, 0}, {1, 1, 0})));
  strict.allow_corner_cutting = true;
  kp::EdgeModel ec(grid, strict);
  EXPECT_TRUE(std::isfinite(ec.cost_between({0, 0, 0}, {1, 1, 0})));
}
