#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "kestrel/common/error.h"
#include "kestrel/dstar_planner/movingai.h"
#include "kestrel/dstar_planner/search.h"

namespace kp = kestrel::planning;

namespace {
const std::string kDir = "../shared/data/movingai-3d/";

void run_subset(const std::string& name, size_t stride, bool with_dstar) {
  const std::string map_path = kDir + name + ".3dmap", scen_path = kDir + name + ".3dmap.3dscen";
  if (!std::ifstream(map_path) || !std::ifstream(scen_path)) GTEST_SKIP() << "missing " << map_path;
  const kp::VoxelMap map = kp::load_voxel_map(map_path);
  const auto scen = kp::load_voxel_scenarios(scen_path);
  ASSERT_GT(scen.size(), 1000u);
  kp::PlanningGrid grid(kp::voxel_benchmark_grid_options());
  kp::fill_voxel_grid(map, &grid);
  kp::SearchOptions so;
  so.cost_scale = 0.0;
  so.allow_corner_cutting = false;
  kp::AStar astar(grid, so);
  kp::DStarLite dstar(grid, so);
  size_t n = 0;
  for (size_t i = 0; i < scen.size(); i += stride, ++n) {
    const auto& s = scen[i];
    const auto r = astar.search(s.start, s.goal);
    ASSERT_EQ(r.status, kp::SearchStatus::kFound) << "line " << s.line;
    EXPECT_NEAR(r.cost, s.optimal_cost, 1e-3) << "line " << s.line;
    if (with_dstar && n % 10 == 0) {
      dstar.set_goal(s.goal);
      dstar.set_start(s.start);
      const auto d = dstar.plan();
      ASSERT_EQ(d.status, kp::SearchStatus::kFound);
      EXPECT_NEAR(d.cost, s.optimal_cost, 1e-3) << "D* Lite, line " << s.line;
    }
  }
  EXPECT_GT(n, 20u);
}
}  // namespace

TEST(MovingAi, SimpleSubsetMatchesOptimalCosts) { run_subset("Simple", 97, true); }
TEST(MovingAi, ComplexSubsetMatchesOptimalCosts) { run_subset("Complex", 400, false); }

TEST(MovingAi, MalformedFilesNameFileAndLine) {
  const std::string p = ::testing::TempDir() + "bad.3dmap";
  {
    std::ofstream(p) << "voxel 4 4 4\n1 2 3\n1 2\n";
  }
  try {
    kp::load_voxel_map(p);
    FAIL() << "expected InputError";
  } catch (const kestrel::InputError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_NE(std::string(e.what()).find("bad.3dmap"), std::string::npos);
  }
  {
    std::ofstream(p) << "voxel 4 4 4\n9 2 3\n";
  }
  EXPECT_THROW(kp::load_voxel_map(p), kestrel::InputError);
  {
    std::ofstream(p) << "version 1\nx.3dmap\n1 2 3 4 5 6 nan 1\n";
  }
  EXPECT_THROW(kp::load_voxel_scenarios(p), kestrel::InputError);
  EXPECT_THROW(kp::load_voxel_map("/nonexistent.3dmap"), kestrel::InputError);
  std::remove(p.c_str());
}
