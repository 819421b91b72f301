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

// A via point inside the iron tank cannot be reached: the planner flies to the nearest free
// cell, the estimate stops closing in, and the no-progress rule skips it instead of hovering until
// max_time_s. The vehicle then flies on to the goal, and the report says what happened.
TEST(Mission, AnUnreachableViaPointIsSkippedAndReported) {
  MissionSpec spec = MissionSpec::load("config/missions/ci_iron_tank.yaml");
  spec.via = {Eigen::Vector3d(5.0, 1.5, 0.8)};  // inside the tank's base
  spec.no_progress_timeout_s = 6.0;
  spec.max_time_s = 90.0;
  spec.pass.max_via_skipped = 1;
  RunOptions options;
  options.quiet = true;
  const MissionResult r = run_mission(spec, options);
  const nlohmann::json j = r.to_json(spec);
  ASSERT_EQ(r.targets.size(), 2u) << j.dump(2);
  EXPECT_EQ(r.targets[0].state, TargetOutcome::State::kSkipped) << j["targets"].dump();
  EXPECT_GT(r.targets[0].estimate_distance_m, spec.goal_tolerance_m);
  EXPECT_EQ(r.targets[1].state, TargetOutcome::State::kReached) << j["targets"].dump();
  EXPECT_TRUE(r.reached_goal);
  EXPECT_EQ(j["via_skipped"], 1);
  EXPECT_EQ(j["targets"][0]["state"], "skipped");
  EXPECT_NE(r.stall_reason.find("via point 1"), std::string::npos) << r.stall_reason;
  EXPECT_TRUE(r.passed) << r.failure;  // one skip allowed here
  // With the default criterion (no skip allowed) the same flight fails, naming the via point.
  spec.pass.max_via_skipped = 0;
  EXPECT_EQ(judge(spec, r, r.true_positions.back()), r.stall_reason);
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
  spec.realtime.map_every_n_frames = 3;
  const MissionResult r = run_mission(spec, options);
  const RealtimeStats& rt = r.realtime;
  EXPECT_TRUE(rt.enabled);
  EXPECT_EQ(rt.camera_rate_hz, 20);
  EXPECT_EQ(rt.map_every_n_frames, 3);
  EXPECT_GT(rt.frames_rendered, 0);
  EXPECT_LE(rt.frames_rendered, rt.frames_expected + 1);
  // Every rendered frame is either taken by the VO or counted as dropped before it.
  EXPECT_EQ(rt.frames_rendered, rt.odometry.frames + rt.camera_dropped);
  // The mapper is offered at least every third frame; each offered frame is mapped or dropped.
  EXPECT_GE(3 * rt.map_offered, rt.odometry.frames);
  EXPECT_LE(rt.map_offered, rt.odometry.frames);
  // The disparity is computed for exactly the frames offered to the mapper, no other.
  EXPECT_EQ(rt.depth.frames, rt.map_offered);
  EXPECT_LT(rt.depth.frames, rt.odometry.frames);
  EXPECT_EQ(rt.map_offered, rt.mapping.frames + rt.map_dropped);
  EXPECT_EQ(rt.mapping.frames, rt.planning.frames);
  EXPECT_EQ(rt.frames_processed, rt.planning.frames);
  EXPECT_EQ(rt.frames_dropped, rt.camera_dropped + rt.map_dropped);
  EXPECT_EQ(static_cast<int>(r.steps.size()), rt.frames_processed);
  EXPECT_EQ(rt.depth.latency_ms.size(), static_cast<size_t>(rt.depth.frames));
  // Latencies are measured from the image stamp, so each later stage's median is not smaller.
  const nlohmann::json j = r.to_json(spec);
  EXPECT_EQ(j["mode"], "real time, one process");
  const auto& st = j["realtime"]["stages"];
  EXPECT_GE(st["stereo_depth"]["latency_ms"]["median"].get<double>(), st["render"]["latency_ms"]["median"].get<double>());
  EXPECT_GE(st["planning"]["latency_ms"]["median"].get<double>(), st["mapping"]["latency_ms"]["median"].get<double>());
  EXPECT_EQ(j["realtime"]["resolution"][0], spec.image_width);
  EXPECT_GE(r.flight_time_s, 3.0);
}

TEST(Mission, RealtimeSettingsAreReadAndValidated) {
  const std::string path = ::testing::TempDir() + "/realtime_mission.yaml";
  const std::string world = "world: " + std::filesystem::absolute("config/worlds/iron_tank.yaml").string() + "\n";
  std::ofstream(path) << world << "realtime: {map_every_n_frames: 5, slam_nice: 12}\n";
  EXPECT_EQ(MissionSpec::load(path).realtime.map_every_n_frames, 5);
  EXPECT_EQ(MissionSpec::load(path).realtime.slam_nice, 12);
  std::ofstream(path) << world << "realtime: {slam_nice: 20}\n";
  EXPECT_THROW(MissionSpec::load(path), InputError);
  std::ofstream(path) << world << "no_progress_timeout_s: -1\n";
  EXPECT_THROW(MissionSpec::load(path), InputError);
  std::ofstream(path) << world << "realtime: {map_every_n_frames: 0}\n";
  try {
    MissionSpec::load(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("realtime.map_every_n_frames"), std::string::npos) << e.what();
  }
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
