#include <gtest/gtest.h>

#include <octomap/OcTree.h>

#include <algorithm>
#include <limits>
#include <random>

#include "kestrel/common/error.h"
#include "kestrel/dstar_planner/grid.h"
#include "test_util.h"

namespace kp = kestrel::planning;
using kp::CellChange;
using kp::GridOptions;
using kp::Index3;
using kp::PlanningGrid;

namespace {

GridOptions small_options(double radius, double unknown = 0.0) {
  GridOptions o;
  o.map_resolution = 0.2;
  o.resolution = 0.2;
  o.safety_radius = radius;
  o.unknown_cost = unknown;
  o.grow_margin_cells = 2;
  return o;
}

void expect_inflation_consistent(const PlanningGrid& g) {
  const auto ref = g.inflation_from_scratch();
  for (size_t i = 0; i < g.num_cells(); ++i) ASSERT_EQ(g.occupied_within_radius(i), ref[i]) << "cell " << i;
}

}  // namespace

TEST(PlanningGrid, SphereMatchesRadius) {
  PlanningGrid g(small_options(1.4));
  // 1.4 m at 0.2 m = 7 cells; offsets with x^2+y^2+z^2 <= 49.
  size_t n = 0;
  for (int z = -7; z <= 7; ++z)
    for (int y = -7; y <= 7; ++y)
      for (int x = -7; x <= 7; ++x) n += (x * x + y * y + z * z <= 49);
  EXPECT_EQ(g.sphere_offsets().size(), n);
  EXPECT_EQ(g.sphere_offsets().front(), (Index3{0, 0, 0}));
}

// Incremental inflation (changed cells only) equals inflation from scratch after every batch,
// including batches that make the grid grow and cells that go back to unknown.
TEST(PlanningGrid, IncrementalInflationEqualsFromScratch) {
  std::mt19937 rng(11);
  for (int world = 0; world < 30; ++world) {
    PlanningGrid g(small_options(0.2 * (rng() % 4), world % 5 == 4 ? 0.7 : 0.0));
    std::vector<Index3> changed;
    for (int batch = 0; batch < 12; ++batch) {
      std::vector<CellChange> ch;
      const int spread = 6 + batch;  // later batches reach outside: growth
      for (int k = 0; k < 20; ++k) {
        const float cost = (rng() % 3 == 0) ? kp::kUnknownCost : float(rng() % 11) / 10.f;
        ch.push_back({{int(rng() % spread) - 3, int(rng() % spread) - 3, int(rng() % 4)}, cost});
      }
      changed.clear();
      g.apply_changes(ch, &changed);
      expect_inflation_consistent(g);
      if (batch % 4 == 3) {  // the blocked flags agree with the brute-force definition
        for (size_t i = 0; i < g.num_cells(); i += 5)
          ASSERT_EQ(g.blocked(i), kp::testing::brute_force_blocked(g, g.coords(i)));
      }
    }
  }
}

// The change list names every cell whose blocked state or cost changed.
TEST(PlanningGrid, ChangeListIsComplete) {
  std::mt19937 rng(5);
  PlanningGrid g(small_options(0.4));
  g.grow_to_include(kp::CellBox{{0, 0, 0}, {12, 12, 6}});
  for (int batch = 0; batch < 50; ++batch) {
    std::vector<uint8_t> blocked(g.num_cells());
    std::vector<float> cost(g.num_cells());
    for (size_t i = 0; i < g.num_cells(); ++i) { blocked[i] = g.blocked(i); cost[i] = g.cost(i); }
    std::vector<CellChange> ch;
    for (int k = 0; k < 5; ++k) ch.push_back({{int(rng() % 12), int(rng() % 12), int(rng() % 6)}, float(rng() % 3) / 2.f});
    std::vector<Index3> changed;
    g.apply_changes(ch, &changed);
    std::vector<uint8_t> listed(g.num_cells(), 0);
    for (const Index3& c : changed) listed[g.id(c)] = 1;
    for (size_t i = 0; i < g.num_cells(); ++i)
      if (blocked[i] != g.blocked(i) || cost[i] != g.cost(i)) {
        ASSERT_TRUE(listed[i]) << i;
      }
  }
}

// Planning resolution coarser than the map: cost = max over known member map cells.
TEST(PlanningGrid, AggregatesMapCellsByMaximum) {
  GridOptions o = small_options(0.0);
  o.map_resolution = 0.08;
  o.resolution = 0.2;
  PlanningGrid g(o);
  std::mt19937 rng(2);
  std::map<std::tuple<int, int, int>, float> truth;
  for (int batch = 0; batch < 20; ++batch) {
    std::vector<CellChange> ch;
    for (int k = 0; k < 40; ++k) {
      const Index3 m{int(rng() % 20) - 5, int(rng() % 20) - 5, int(rng() % 10)};
      const float c = rng() % 4 == 0 ? kp::kUnknownCost : float(rng() % 100) / 100.f;
      ch.push_back({m, c});
      truth[{m.x, m.y, m.z}] = c;
    }
    g.apply_changes(ch);
    std::map<std::tuple<int, int, int>, float> expect;
    for (const auto& [k, v] : truth) {
      if (v == kp::kUnknownCost) continue;
      const auto [x, y, z] = k;
      // A map cell belongs to the planning cell containing its centre.
      // Exact in units of 0.04 m: centre = (2m+1) units, planning cell = 5 units (ties go up).
      auto pc = [](int m) { return int(std::floor((2.0 * m + 1.0) / 5.0)); };
      const Index3 p{pc(x), pc(y), pc(z)};
      auto key = std::make_tuple(p.x, p.y, p.z);
      expect[key] = expect.count(key) ? std::max(expect[key], v) : v;
    }
    for (size_t i = 0; i < g.num_cells(); ++i) {
      const Index3 c = g.coords(i);
      auto it = expect.find({c.x, c.y, c.z});
      ASSERT_FLOAT_EQ(g.cost(i), it == expect.end() ? 0.f : it->second);
    }
  }
}

TEST(PlanningGrid, RejectsBadCostsAndOptions) {
  PlanningGrid g(small_options(0.4));
  EXPECT_THROW(g.apply_changes({{{0, 0, 0}, std::numeric_limits<float>::quiet_NaN()}}), kestrel::InputError);
  EXPECT_THROW(g.apply_changes({{{0, 0, 0}, 1.5f}}), kestrel::InputError);
  EXPECT_THROW(g.apply_changes({{{0, 0, 0}, -0.5f}}), kestrel::InputError);
  GridOptions bad = small_options(0.4);
  bad.resolution = 0.1;  // finer than the map
  EXPECT_THROW(PlanningGrid{bad}, kestrel::InputError);
  bad = small_options(-1);
  EXPECT_THROW(PlanningGrid{bad}, kestrel::InputError);
}

TEST(PlanningGrid, GrowthKeepsCostsAndCounters) {
  PlanningGrid g(small_options(0.6));
  g.apply_changes({{{0, 0, 0}, 1.f}, {{2, 0, 0}, 0.3f}});
  const auto gen = g.generation();
  g.apply_changes({{{40, -30, 9}, 1.f}});  // far away: growth
  EXPECT_GT(g.generation(), gen);
  EXPECT_TRUE(g.contains({40, -30, 9}));
  EXPECT_FLOAT_EQ(g.cost(g.id({2, 0, 0})), 0.3f);
  EXPECT_TRUE(g.occupied(g.id({0, 0, 0})));
  expect_inflation_consistent(g);
}

TEST(PlanningGrid, LoadsOctree) {
  octomap::OcTree tree(0.2);
  for (int i = 0; i < 5; ++i) tree.updateNode(octomap::point3d(1.1f + 0.2f * i, 0.5f, 0.3f), true);
  tree.updateNode(octomap::point3d(-1.1f, -0.5f, 0.3f), false);
  PlanningGrid g(small_options(0.4));
  g.load_octree(tree);
  const size_t occ = g.id(g.cell_of({1.5, 0.5, 0.3}));
  EXPECT_TRUE(g.occupied(occ));
  EXPECT_NEAR(g.cost(occ), tree.search(1.5, 0.5, 0.3)->getOccupancy(), 1e-6);
  const size_t fr = g.id(g.cell_of({-1.1, -0.5, 0.3}));
  EXPECT_FALSE(g.occupied(fr));
  EXPECT_NEAR(g.cost(fr), tree.search(-1.1, -0.5, 0.3)->getOccupancy(), 1e-6);
  expect_inflation_consistent(g);
  octomap::OcTree wrong(0.1);
  wrong.updateNode(octomap::point3d(0, 0, 0), true);
  EXPECT_THROW(g.load_octree(wrong), kestrel::InputError);
}

// Growth rescans only the slabs next to the faces that moved: grow through each of the six faces
// in turn (and then several at once) with occupied cells lining every face and corner of the old
// box, so a missed or double-counted spill shows up against the from-scratch counters.
TEST(PlanningGrid, GrowthThroughEachFaceKeepsCounters) {
  const double radius = 0.8;  // 4 cells
  std::mt19937 rng(7);
  for (int face = 0; face < 7; ++face) {
    PlanningGrid g(small_options(radius));
    std::vector<CellChange> wall;
    std::uniform_int_distribution<int> u(0, 11);
    for (int i = 0; i < 300; ++i) wall.push_back({{u(rng), u(rng), u(rng)}, 1.f});
    for (int a = 0; a <= 11; a += 11)
      for (int b = 0; b <= 11; b += 11)
        for (int c = 0; c <= 11; c += 11) wall.push_back({{a, b, c}, 1.f});
    g.apply_changes(wall);
    const kp::CellBox before = g.bounds();
    expect_inflation_consistent(g);
    const int lo[3] = {before.lo.x, before.lo.y, before.lo.z};
    Index3 far{5, 5, 5};
    int* f[3] = {&far.x, &far.y, &far.z};
    if (face < 6) {
      const int k = face / 2;
      *f[k] = face % 2 == 0 ? lo[k] - 3 : lo[k] + before.size[k] + 2;
    } else {
      far = {before.lo.x - 2, before.lo.y + before.size[1] + 1, before.lo.z - 1};
    }
    std::vector<Index3> changed;
    g.apply_changes({{far, 0.2f}}, &changed);  // free cell: the growth alone must keep counters right
    ASSERT_NE(g.bounds(), before) << "face " << face;
    expect_inflation_consistent(g);
    for (size_t i = 0; i < g.num_cells(); ++i)
      ASSERT_EQ(g.blocked(i), kestrel::planning::testing::brute_force_blocked(g, g.coords(i)))
          << "face " << face << " cell " << i;
  }
}

// Obstacle hold (GridOptions::obstacle_hold_s): a cell that stops being occupied keeps blocking
// until hold seconds of map time after, renewed by every occupied value meanwhile; released cells
// are reported as changed and the inflation counters stay exact throughout.
TEST(PlanningGrid, ObstacleHoldKeepsAFlickeringCellBlockedUntilItExpires) {
  GridOptions o = small_options(0.4);
  o.obstacle_hold_s = 2.0;
  PlanningGrid g(o);
  std::vector<Index3> changed;
  const Index3 c{0, 0, 0}, side{2, 0, 0};
  auto set = [&](float cost, double t) {
    changed.clear();
    g.apply_changes({{c, cost}}, &changed, t);
    expect_inflation_consistent(g);
  };
  set(0.9f, 10.0);
  ASSERT_TRUE(g.occupied(g.id(c)));
  set(0.2f, 10.1);  // seen through: held
  EXPECT_TRUE(g.occupied(g.id(c)));
  EXPECT_TRUE(g.blocked(g.id(side)));
  EXPECT_EQ(g.held_cells(), 1u);
  EXPECT_TRUE(changed.empty()) << "a held cell changes nothing the search must see";
  set(0.8f, 11.5);  // hit again within the hold: occupied, hold ended
  EXPECT_EQ(g.held_cells(), 0u);
  set(0.3f, 11.6);  // a new hold, until 13.6
  changed.clear();
  g.apply_changes({}, &changed, 13.5);  // an empty batch still advances map time
  EXPECT_TRUE(g.occupied(g.id(c)));
  g.apply_changes({}, &changed, 13.6);
  EXPECT_FALSE(g.occupied(g.id(c)));
  EXPECT_FLOAT_EQ(g.cost(g.id(c)), 0.3f) << "released with the map's newest value";
  EXPECT_FALSE(g.blocked(g.id(side)));
  EXPECT_EQ(g.held_cells(), 0u);
  EXPECT_NE(std::find(changed.begin(), changed.end(), c), changed.end());
  EXPECT_NE(std::find(changed.begin(), changed.end(), side), changed.end());
  expect_inflation_consistent(g);
}

TEST(PlanningGrid, ObstacleHoldNeedsStampsAndCanBeOff) {
  for (const bool stamped : {false, true}) {
    GridOptions o = small_options(0.2);
    o.obstacle_hold_s = stamped ? 0.0 : 2.0;  // stamped with hold 0, or hold without stamps
    PlanningGrid g(o);
    const Index3 c{1, 1, 1};
    const double t0 = stamped ? 1.0 : std::numeric_limits<double>::quiet_NaN();
    g.apply_changes({{c, 0.9f}}, nullptr, t0);
    g.apply_changes({{c, 0.1f}}, nullptr, stamped ? 1.1 : t0);
    EXPECT_FALSE(g.occupied(g.id(c))) << (stamped ? "hold 0" : "no stamp");
    EXPECT_EQ(g.held_cells(), 0u);
  }
  GridOptions bad = small_options(0.2);
  bad.obstacle_hold_s = -1.0;
  EXPECT_THROW(PlanningGrid{bad}, kestrel::InputError);
}

// With map cells finer than planning cells the hold is on the planning cell's aggregate: a
// planning cell stays occupied while any of its members flickers back within the hold.
TEST(PlanningGrid, ObstacleHoldOnAggregatedCells) {
  GridOptions o = small_options(0.0);
  o.map_resolution = 0.1;
  o.obstacle_hold_s = 1.0;
  PlanningGrid g(o);
  const Index3 a{0, 0, 0}, b{1, 0, 0};  // two map cells of planning cell (0, 0, 0)
  const Index3 p = g.planning_cell_of_map(a);
  ASSERT_EQ(p, g.planning_cell_of_map(b));
  g.apply_changes({{a, 0.9f}, {b, 0.1f}}, nullptr, 0.0);
  g.apply_changes({{a, 0.1f}}, nullptr, 0.5);  // the aggregate drops: held until 1.5
  EXPECT_TRUE(g.occupied(g.id(p)));
  g.apply_changes({{b, 0.2f}}, nullptr, 1.2);  // another member changes, still free: still held
  EXPECT_TRUE(g.occupied(g.id(p)));
  g.apply_changes({}, nullptr, 1.5);
  EXPECT_FALSE(g.occupied(g.id(p)));
  EXPECT_FLOAT_EQ(g.cost(g.id(p)), 0.2f);
  expect_inflation_consistent(g);
}
