#include <gtest/gtest.h>

#include <octomap/OcTree.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <random>

#include "kestrel/common/error.h"
#include "kestrel/dstar_planner/octree_io.h"
#include "kestrel/dstar_planner/planner.h"
#include "test_util.h"

namespace kp = kestrel::planning;
using kp::PlanStatus;
using Eigen::Vector3d;

namespace {

kp::PlannerOptions options(double radius = 0.4) {
  kp::PlannerOptions o;
  o.grid.map_resolution = o.grid.resolution = 0.2;
  o.grid.safety_radius = radius;
  o.snap_radius = 1.0;
  o.domain_margin = 1.0;
  return o;
}

// A closed box shell of occupied map cells around [lo, hi] (cell indices, inclusive walls).
std::vector<kp::CellChange> shell(kp::Index3 lo, kp::Index3 hi) {
  std::vector<kp::CellChange> ch;
  for (int z = lo.z; z <= hi.z; ++z)
    for (int y = lo.y; y <= hi.y; ++y)
      for (int x = lo.x; x <= hi.x; ++x)
        if (x == lo.x || x == hi.x || y == lo.y || y == hi.y || z == lo.z || z == hi.z) ch.push_back({{x, y, z}, 1.f});
  return ch;
}

struct TreePlan {
  std::unique_ptr<kp::Planner> planner;
  kp::PlanResult result;
};
TreePlan plan_on_tree(const octomap::OcTree& tree, kp::PlannerOptions o, const Vector3d& start, const Vector3d& goal) {
  o.grid.map_resolution = tree.getResolution();
  TreePlan t{std::make_unique<kp::Planner>(o), {}};
  t.planner->load_octree(tree);
  t.planner->update_start(start);
  t.planner->set_goal(goal);
  t.result = t.planner->plan();
  return t;
}

void expect_clear(const kp::Planner& p, const kp::PlanResult& r) {
  for (const Vector3d& q : r.smoothed_path) {
    const kp::Index3 c = p.grid().cell_of(q);
    ASSERT_TRUE(p.grid().contains(c));
    ASSERT_FALSE(kp::testing::brute_force_blocked(p.grid(), c));
  }
}

}  // namespace

TEST(Planner, ReportsMissingGoalAndStart) {
  kp::Planner p(options());
  EXPECT_EQ(p.plan().status, PlanStatus::kNoGoal);
  p.set_goal({3, 3, 1});
  EXPECT_EQ(p.plan().status, PlanStatus::kNoStart);
  p.update_start(Eigen::Isometry3d(Eigen::Translation3d(0.1, 0.1, 1.0)));
  const auto r = p.plan();
  EXPECT_EQ(r.status, PlanStatus::kPathValid);
  EXPECT_TRUE(r.has_path());
  p.clear_goal();
  EXPECT_EQ(p.plan().status, PlanStatus::kNoGoal);
}

TEST(Planner, RejectsNonFiniteInput) {
  kp::Planner p(options());
  EXPECT_THROW(p.set_goal({std::nan(""), 0, 0}), kestrel::InputError);
  EXPECT_THROW(p.update_start({0, INFINITY, 0}), kestrel::InputError);
  kp::PlannerOptions bad = options();
  bad.snap_radius = -1;
  EXPECT_THROW(kp::Planner{bad}, kestrel::InputError);
}

// The path reacts to every change: a wall across the old path forces a detour, and the new
// path never passes through the new obstacle (no silent old path).
TEST(Planner, ReplansAroundNewObstacles) {
  kp::Planner p(options());
  p.set_goal({6.1, 1.1, 1.1});
  p.update_start({0.1, 1.1, 1.1});
  // Floor and ceiling so the world is bounded in z.
  std::vector<kp::CellChange> bounds;
  for (int x = -5; x <= 35; ++x)
    for (int y = -5; y <= 15; ++y) { bounds.push_back({{x, y, 0}, 0.9f}); bounds.push_back({{x, y, 12}, 0.9f}); }
  p.apply_changes(bounds);
  const auto first = p.plan();
  ASSERT_EQ(first.status, PlanStatus::kPathValid);
  std::vector<kp::CellChange> wall;
  for (int y = -5; y <= 10; ++y)
    for (int z = 1; z <= 11; ++z) wall.push_back({{15, y, z}, 0.95f});
  p.apply_changes(wall);
  p.update_start(first.raw_path[1]);
  const auto second = p.plan();
  ASSERT_EQ(second.status, PlanStatus::kPathValid);
  EXPECT_GT(second.cost, first.cost);
  expect_clear(p, second);
  // The wall disappears again: back to the straight path cost.
  for (auto& c : wall) c.cost = 0.1f;
  p.apply_changes(wall);
  p.update_start({0.1, 1.1, 1.1});
  const auto third = p.plan();
  ASSERT_EQ(third.status, PlanStatus::kPathValid);
  EXPECT_NEAR(third.cost, first.cost, 0.05 * first.cost);  // cell costs 0.1 now on the wall line
}

TEST(Planner, GoalInObstacleSnapsToNearestFreeCell) {
  kp::Planner p(options(0.2));
  p.apply_changes({{{10, 10, 5}, 1.f}});
  p.set_goal({2.1, 2.1, 1.1});  // cell (10,10,5)
  p.update_start({0.1, 0.1, 1.1});
  const auto r = p.plan();
  EXPECT_EQ(r.status, PlanStatus::kGoalInObstacle);
  EXPECT_TRUE(r.fallback_used);
  ASSERT_TRUE(r.has_path());
  EXPECT_LE((r.goal_used - Vector3d(2.1, 2.1, 1.1)).norm(), 1.0);
  EXPECT_FALSE(p.grid().blocked(p.grid().id(p.grid().cell_of(r.goal_used))));
  expect_clear(p, r);
}

TEST(Planner, GoalInsideLargeObstacleWithoutFreeCellNearby) {
  kp::Planner p(options(0.2));
  std::vector<kp::CellChange> block;
  for (int z = 0; z < 16; ++z)
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) block.push_back({{x, y, z}, 1.f});
  p.apply_changes(block);
  p.set_goal({1.6, 1.6, 1.6});
  p.update_start({-3, -3, 1});
  const auto r = p.plan();
  EXPECT_EQ(r.status, PlanStatus::kGoalInObstacle);
  EXPECT_FALSE(r.has_path());
}

TEST(Planner, EnclosedGoalIsUnreachableAndBounded) {
  kp::Planner p(options(0.2));
  p.apply_changes(shell({0, 0, 0}, {12, 12, 12}));
  p.set_goal({1.3, 1.3, 1.3});  // inside the hollow box, free
  p.update_start({-4, -4, 1});
  const auto r = p.plan();
  EXPECT_EQ(r.status, PlanStatus::kGoalUnreachable);
  EXPECT_FALSE(r.has_path());
  EXPECT_LT(r.expansions, 2000u);  // only the enclosed region is searched (goal-rooted search)
  // A tiny expansion budget reports the limit instead of a path.
  kp::PlannerOptions o = options(0.2);
  o.search.max_expansions = 5;
  kp::Planner q(o);
  q.set_goal({5, 5, 1});
  q.update_start({0, 0, 1});
  EXPECT_EQ(q.plan().status, PlanStatus::kExpansionLimit);
}

TEST(Planner, StartInsideInflationEscapesToNearestFreeCell) {
  kp::Planner p(options(0.6));
  p.apply_changes({{{0, 0, 5}, 1.f}});
  p.update_start({0.3, 0.1, 1.1});  // 1 cell from the obstacle, radius 3 cells
  p.set_goal({4, 0.1, 1.1});
  const auto r = p.plan();
  EXPECT_EQ(r.status, PlanStatus::kStartInObstacle);
  EXPECT_TRUE(r.fallback_used);
  ASSERT_TRUE(r.has_path());
  expect_clear(p, r);
}

TEST(Planner, PlansOnAnOctree) {
  octomap::OcTree tree(0.1);
  for (float y = -1.f; y <= 1.f; y += 0.05f)
    for (float z = 0.f; z <= 2.f; z += 0.05f) tree.updateNode(octomap::point3d(2.f, y, z), true);
  const TreePlan t = plan_on_tree(tree, options(0.4), {0, 0, 1}, {4, 0, 1});
  const kp::Planner& p = *t.planner;
  const kp::PlanResult& r = t.result;
  ASSERT_EQ(r.status, PlanStatus::kPathValid);
  EXPECT_GT(r.raw_length_m, 4.0);  // detour around the wall
  expect_clear(p, r);
  EXPECT_LE(r.length_m, r.raw_length_m + 1e-9);
}

// Real map: FR-079 corridor. Plan along the corridor with a 0.3 m clearance.
TEST(Planner, PlansAcrossTheRealCorridorMap) {
  const std::string path = "../shared/data/octomap/geb079.bt";
  if (!std::ifstream(path)) GTEST_SKIP() << "missing " << path;
  octomap::OcTree tree(0.1);
  ASSERT_TRUE(tree.readBinary(path));
  kp::PlannerOptions o;
  o.grid.resolution = 0.2;
  o.grid.safety_radius = 0.3;
  const TreePlan t = plan_on_tree(tree, o, {0.0, 0.0, 1.0}, {25.0, 0.0, 1.0});
  const kp::Planner& p = *t.planner;
  const kp::PlanResult& r = t.result;
  EXPECT_TRUE(r.status == PlanStatus::kPathValid || r.status == PlanStatus::kStartInObstacle ||
              r.status == PlanStatus::kGoalInObstacle)
      << kp::to_string(r.status);
  ASSERT_TRUE(r.has_path());
  EXPECT_GT(r.length_m, 24.0);
  for (const Vector3d& q : r.smoothed_path) ASSERT_FALSE(p.grid().blocked(p.grid().id(p.grid().cell_of(q))));
}

TEST(OctreeIo, CorruptAndTruncatedFilesAreInputErrors) {
  const std::string dir = ::testing::TempDir();
  const std::string empty = dir + "empty.bt", junk = dir + "junk.bt", cut = dir + "cut.bt", txt = dir + "map.txt";
  std::ofstream(empty).close();
  std::ofstream(junk) << "this is not an octree\n";
  std::ofstream(txt) << "x";
  EXPECT_THROW(kp::read_octree_file(empty), kestrel::InputError);
  EXPECT_THROW(kp::read_octree_file(junk), kestrel::InputError);
  EXPECT_THROW(kp::read_octree_file(txt), kestrel::InputError);
  EXPECT_THROW(kp::read_octree_file(dir + "missing.bt"), kestrel::InputError);
  const std::string real = "../shared/data/octomap/geb079.bt";
  std::ifstream in(real, std::ios::binary);
  if (!in) GTEST_SKIP() << "missing " << real;
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_THROW(kp::read_octree_file(cut), kestrel::InputError);
  EXPECT_NO_THROW(kp::read_octree_file(real));
  for (const auto& p : {empty, junk, cut, txt}) std::remove(p.c_str());
}

// reserve() allocates the box once: deltas inside it do not grow the grid (generation unchanged),
// and the plan equals the one on a grid that grew on demand when the world is closed by walls
// (same reachable cells, so the same optimal cost). Bad boxes are InputErrors.
TEST(Planner, ReserveAllocatesOnceAndKeepsPlans) {
  const auto world = shell({-3, -3, 0}, {40, 12, 12});
  kp::Planner grown(options()), reserved(options());
  reserved.reserve({-2.0, -2.0, -1.0}, {10.0, 4.0, 4.0});
  const uint64_t gen = reserved.grid().generation();
  for (kp::Planner* p : {&grown, &reserved}) {
    p->apply_changes(world);
    p->set_goal({6.1, 1.1, 1.1});
    p->update_start({0.1, 1.1, 1.1});
  }
  EXPECT_EQ(reserved.grid().generation(), gen);
  const auto a = grown.plan(), b = reserved.plan();
  ASSERT_EQ(a.status, PlanStatus::kPathValid);
  ASSERT_EQ(b.status, PlanStatus::kPathValid);
  EXPECT_NEAR(a.cost, b.cost, 1e-9 * a.cost);
  EXPECT_THROW(reserved.reserve({0, 0, 0}, {-1, 1, 1}), kestrel::InputError);
  EXPECT_THROW(reserved.reserve({0, 0, NAN}, {1, 1, 1}), kestrel::InputError);
}

// The obstacle hold through the facade: a wall that the map shows for one stamped delta and then
// clears keeps the plan around it for obstacle_hold_s of map time; the released cells reach D* Lite,
// whose next plan goes straight again.
TEST(Planner, ObstacleHoldKeepsAFlickeringWallInThePlanUntilItExpires) {
  kp::PlannerOptions o = options(0.2);
  o.grid.obstacle_hold_s = 1.0;
  kp::Planner planner(o);
  planner.reserve(Vector3d(-1, -3, -1), Vector3d(5, 3, 1));
  planner.update_start(Vector3d(0.1, 0.1, 0.1));
  planner.set_goal(Vector3d(4.1, 0.1, 0.1));
  const kp::PlanResult straight = planner.plan();
  ASSERT_EQ(straight.status, PlanStatus::kPathValid);
  std::vector<kp::CellChange> wall, gone;
  for (int y = -3; y <= 3; ++y)
    for (int z = -1; z <= 1; ++z) {
      wall.push_back({{10, y, z}, 1.f});  // x 2.0-2.2 m across the straight line
      gone.push_back({{10, y, z}, 0.1f});
    }
  planner.apply_changes(wall, 10.0);
  planner.apply_changes(gone, 10.1);  // the map clears it at once (a flickering thin structure)
  const kp::PlanResult held = planner.plan();
  ASSERT_EQ(held.status, PlanStatus::kPathValid);
  EXPECT_GT(held.length_m, straight.length_m + 0.1) << "the held wall must still be avoided";
  expect_clear(planner, held);
  planner.apply_changes({}, 11.1);  // map time passes: released
  const kp::PlanResult after = planner.plan();
  ASSERT_EQ(after.status, PlanStatus::kPathValid);
  EXPECT_NEAR(after.length_m, straight.length_m, 1e-6);
}
