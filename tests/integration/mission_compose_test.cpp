// The closed-loop mission over DDS, composed two ways: every component in one process
// (config/mission_one_process.yaml) and one component per supervised process
// (config/mission_multi_process.yaml). In lockstep both must reach the goal of ci_iron_tank and
// produce the same flight: same frames, same scores, same final position, bit for bit.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "mission_util.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

nlohmann::json run_mission(const std::string& shipped, const std::string& tag) {
  const std::string dir = mission_tmpdir(tag);
  const std::string out = dir + "/out";
  const std::string launch = mission_launch_file(shipped, dir, "launch.yaml", out);
  Child c = spawn({kestrel_bin(), "launch", launch}, dir + "/launch.log");
  const double t0 = wall_s();
  const int code = wait_exit(c, 900);
  std::printf("[ %s ] exit %d after %.1f s (log %s)\n", shipped.c_str(), code, wall_s() - t0, c.log_path.c_str());
  EXPECT_EQ(code, 0) << read_file(c.log_path).substr(0, 20000);
  return read_report(out);
}

TEST(MissionCompose, OneProcessAndMultiProcessLockstepRunsAreIdentical) {
  if (!std::ifstream("config/missions/ci_iron_tank.yaml")) GTEST_SKIP() << "run from the repository root";
  const nlohmann::json one = run_mission("mission_one_process.yaml", "one");
  const nlohmann::json multi = run_mission("mission_multi_process.yaml", "multi");
  for (const auto* r : {&one, &multi}) {
    std::printf("%s\n", r->dump().substr(0, 4000).c_str());
    EXPECT_TRUE(r->value("reached_goal", false));
    EXPECT_TRUE(r->value("passed", false)) << r->value("failure", std::string("?"));
    EXPECT_EQ(r->value("collisions", -1), 0);
    EXPECT_GE(r->value("min_clearance_m", 0.0), 1.0);
    // A lockstep run that had to hover on a timeout is not comparable: the watchdog kicked in.
    EXPECT_EQ(r->value("stale_steps", -1), 0);
    EXPECT_GT(r->value("frames", 0), 20);
  }
  for (const char* key : {"reached_goal", "frames", "collisions", "min_clearance_m", "min_ground_clearance_m",
                          "path_length_m", "ate_rmse_m", "flight_time_s", "final_position"})
    EXPECT_EQ(one.value(key, nlohmann::json()), multi.value(key, nlohmann::json())) << key;
}

}  // namespace
}  // namespace kestrel::test
