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
  // SLAM ran in the loop: nodes from the VO keyframes, the flown estimate is the corrected one.
  EXPECT_TRUE(r.slam.enabled);
  EXPECT_GT(r.slam.nodes, 10);
  EXPECT_DOUBLE_EQ(r.slam.ate_slam_rmse_m, r.ate_rmse_m);
  EXPECT_GT(r.slam.ate_vo_rmse_m, 0.0);
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/report.json"));
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/map.png"));
}

// Real time: a few wall-clock seconds; checks the frame accounting, not the speed (that depends
// on the machine's load).
TEST(Mission, RealtimeRunAccountsForEveryFrame) {
  MissionSpec spec = MissionSpec::load("config/missions/ci_iron_tank.yaml");
  spec.max_time_s = 3.0;
  RunOptions options;
  options.quiet = true;
  options.realtime = true;
  options.realtime_rate_hz = 20;
  const MissionResult r = run_mission(spec, options);
  EXPECT_TRUE(r.realtime.enabled);
  EXPECT_EQ(r.realtime.camera_rate_hz, 20);
  EXPECT_GT(r.realtime.frames_rendered, 0);
  EXPECT_LE(r.realtime.frames_rendered, r.realtime.frames_expected + 1);
  EXPECT_LE(r.realtime.frames_processed + r.realtime.frames_dropped, r.realtime.frames_rendered);
  EXPECT_EQ(static_cast<int>(r.steps.size()), r.realtime.frames_processed);
  EXPECT_EQ(r.to_json(spec)["mode"], "real time, one process");
  EXPECT_GE(r.flight_time_s, 3.0);
}

TEST(Mission, SlamSettingsAreReadAndValidated) {
  const std::string path = ::testing::TempDir() + "/slam_mission.yaml";
  std::ofstream(path) << "world: " << std::filesystem::absolute("config/worlds/iron_tank.yaml").string()
                      << "\nslam: {enabled: false, keyframe_translation_m: 0.5, min_inliers: 30}\n";
  const MissionSpec spec = MissionSpec::load(path);
  EXPECT_FALSE(spec.slam.enabled);
  EXPECT_DOUBLE_EQ(spec.slam.keyframe_translation_m, 0.5);
  EXPECT_EQ(spec.slam.min_inliers, 30);
  std::ofstream(path) << "world: " << std::filesystem::absolute("config/worlds/iron_tank.yaml").string()
                      << "\nslam: {loop_treshold: 0.2}\n";
  try {
    MissionSpec::load(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("slam.loop_treshold: unknown parameter"), std::string::npos) << e.what();
  }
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
