// A short closed-loop mission at reduced resolution: the whole pipeline must bring the
// vehicle to its goal around the iron tank without collision, on its estimated pose.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "kestrel/common/error.h"
#include "kestrel/mission/mission.h"

namespace kestrel::mission {
namespace {

TEST(Mission, ShortIronTankMissionReachesTheGoalCollisionFree) {
  const std::string file = "config/missions/ci_iron_tank.yaml";
  ASSERT_TRUE(std::filesystem::exists(file));
  const MissionSpec spec = MissionSpec::load(file);
  RunOptions options;
  options.out_dir = ::testing::TempDir() + "/mission_ci";
  options.quiet = true;
  const MissionResult r = run_mission(spec, options);
  EXPECT_TRUE(r.reached_goal) << r.to_json(spec).dump(2);
  EXPECT_EQ(r.collisions, 0);
  EXPECT_GE(r.min_clearance_m, spec.pass.min_clearance_m);
  EXPECT_GT(r.optimal_length_m, 0.0);
  EXPECT_LT(r.ate_rmse_m, 0.5);
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/report.json"));
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/map.png"));
}

TEST(Mission, MalformedMissionFileNamesTheKey) {
  const std::string path = ::testing::TempDir() + "/bad_mission.yaml";
  std::ofstream(path) << "world: config/worlds/iron_tank.yaml\nvehicle: {max_sped_mps: 2}\n";
  try {
    MissionSpec::load(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("vehicle.max_sped_mps: unknown parameter"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kestrel::mission
