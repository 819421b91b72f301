// The DDS-composed closed-loop mission (config/secure-mission.yaml: one process per component)
// with DDS-Security: it must still reach its goal, a ground-viewer identity can watch it live and
// a participant without an identity sees nothing of it.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "mission_util.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

TEST(SecureMission, ReachesTheGoalWatchedOnlyByAnIdentity) {
  if (!std::ifstream("config/missions/ci_iron_tank.yaml")) GTEST_SKIP() << "run from the repository root";
  if (std::system("openssl version >/dev/null 2>&1") != 0) GTEST_SKIP() << "the openssl command is not installed";
  const std::string dir = mission_tmpdir("secure");
  std::string out;
  ASSERT_EQ(run({kestrel_bin(), "security", "init", dir + "/keys", "--base", "config/cyclonedds/loopback.xml"}, &out,
                60),
            0)
      << out;
  const std::string report_dir = dir + "/out";
  // The shipped file, with its key store and report folder moved into this test's directory.
  std::string text = read_file("config/secure-mission.yaml");
  const std::string keys_line = "dds_config: ../out/security/onboard.xml";
  const size_t at = text.find(keys_line);
  ASSERT_NE(at, std::string::npos) << "config/secure-mission.yaml no longer names ../out/security/onboard.xml";
  text.replace(at, keys_line.size(), "dds_config: " + dir + "/keys/onboard.xml");
  for (size_t pos = text.find("out_dir: "); pos != std::string::npos; pos = text.find("out_dir: ", pos + 1))
    text.replace(pos, text.find('\n', pos) - pos, "out_dir: " + report_dir);
  const std::string launch = dir + "/launch.yaml";
  write_file(launch, text);
  Child c = spawn({kestrel_bin(), "launch", launch}, dir + "/launch.log");
  const double t0 = wall_s();

  // While it flies: the viewer identity receives odometry, a participant without one does not.
  EXPECT_EQ(run({kestrel_bin(), "topic", "echo", "/odom", "--count", "1", "--wait", "120", "--dds-config",
                 dir + "/keys/ground-viewer.xml"},
                &out, 180),
            0)
      << out;
  EXPECT_NE(out.find("pose"), std::string::npos) << out;
  EXPECT_NE(run({kestrel_bin(), "topic", "echo", "/odom", "--count", "1", "--wait", "8"}, &out, 30), 0) << out;

  const int code = wait_exit(c, 1200);
  std::printf("[ secure mission ] exit %d after %.1f s (log %s)\n", code, wall_s() - t0, c.log_path.c_str());
  EXPECT_EQ(code, 0) << read_file(c.log_path).substr(0, 20000);
  const nlohmann::json r = read_report(report_dir);
  std::printf("%s\n", r.dump().substr(0, 2000).c_str());
  EXPECT_TRUE(r.value("reached_goal", false));
  EXPECT_TRUE(r.value("passed", false)) << r.value("failure", std::string("?"));
  EXPECT_EQ(r.value("collisions", -1), 0);
}

}  // namespace
}  // namespace kestrel::test
