// The VO's restart state file: round trip, absence, and every kind of damage named.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "kestrel/common/error.h"
#include "kestrel/stereo_odometry/resume_state.h"

namespace so = kestrel::stereo_odometry;

namespace {
std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("kestrel-vo-state-" + std::to_string(::getpid()) + "-" + name))
      .string();
}
void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }
}  // namespace

TEST(ResumeState, RoundTripKeepsPoseStampAndRun) {
  const std::string path = temp_path("roundtrip");
  so::ResumeState s;
  s.run_id = "1a2b3c";
  s.stamp_ns = 1234567890123;
  s.T_odom_base = Eigen::Translation3d(1.5, -2.25, 3.0) * Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.1, 0.2, 1).normalized());
  so::save_resume_state(path, s);
  const auto back = so::load_resume_state(path);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->run_id, "1a2b3c");
  EXPECT_EQ(back->stamp_ns, 1234567890123);
  EXPECT_TRUE(back->T_odom_base.isApprox(s.T_odom_base, 1e-12));
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp")) << "the temp file is renamed, not left behind";
  std::filesystem::remove(path);
}

TEST(ResumeState, AMissingFileIsNoState) { EXPECT_FALSE(so::load_resume_state(temp_path("absent")).has_value()); }

TEST(ResumeState, DamageIsAnInputErrorNamingTheKeyAndLine) {
  const std::string path = temp_path("damaged");
  const std::string good_head = "kestrel_vo_state 1\nrun abc\nstamp_ns 5\n";
  struct Case {
    std::string text, key;
    int line;
  };
  const Case cases[] = {
      {"", "kestrel_vo_state", 1},
      {"kestrel_vo_state 2\n", "kestrel_vo_state", 1},
      {"kestrel_vo_state 1\nrun abc\n", "stamp_ns", 3},           // truncated
      {"kestrel_vo_state 1\nrun abc\nstamp_ns x\n", "stamp_ns", 3},
      {good_head + "pose 1 2 3 0 0 0\n", "pose", 4},               // 6 numbers
      {good_head + "pose 1 nan 3 0 0 0 1\n", "pose", 4},
      {good_head + "pose 1 2 3 0 0 0 2\n", "pose", 4},             // not a unit quaternion
      {"kestrel_vo_state 1\nstamp_ns 5\n", "run", 2},              // key out of order
  };
  for (const Case& c : cases) {
    write(path, c.text);
    try {
      so::load_resume_state(path);
      ADD_FAILURE() << "accepted: " << c.text;
    } catch (const kestrel::InputError& e) {
      EXPECT_EQ(e.field(), c.key) << c.text << " -> " << e.what();
      EXPECT_EQ(e.line(), c.line) << c.text << " -> " << e.what();
      EXPECT_EQ(e.source(), path);
    }
  }
  std::filesystem::remove(path);
}
