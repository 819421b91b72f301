// DDS-Security end to end: `kestrel security init` makes the key store, a real `kestrel launch`
// process runs on the `onboard` identity, and separate `kestrel` processes try to read and to
// command it with no identity, an identity from another CA, the ground-viewer identity with
// forged permissions, the ground-viewer identity and the ground-operator identity.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

#include "process_util.h"

namespace kestrel::test {
namespace {

bool have_openssl() { return std::system("openssl version >/dev/null 2>&1") == 0; }

bool contains(const std::string& s, const std::string& needle) { return s.find(needle) != std::string::npos; }

class SecureDomain : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!have_openssl()) GTEST_SKIP() << "the openssl command is not installed";
    dir_ = test_dir("security-it");
    std::string out;
    ASSERT_EQ(run({kestrel_bin(), "security", "init", dir_ + "/keys", "--base", "config/cyclonedds/loopback.xml"},
                  &out, 60),
              0)
        << out;
    write_file(dir_ + "/onboard.yaml",
               "dds_config: " + dir_ + "/keys/onboard.xml\n"
               "processes:\n"
               "  - name: onboard\n"
               "    components:\n"
               "      - {type: demo_source, name: source, parameters: {rate_hz: 20, count: 0}}\n"
               "      - {type: dstar_planner, name: planner}\n");
    onboard_ = spawn({kestrel_bin(), "launch", dir_ + "/onboard.yaml"}, dir_ + "/onboard.log");
    // Running and reachable with a valid identity before any negative check means anything.
    ASSERT_TRUE(eventually(
        [&] {
          return run({kestrel_bin(), "topic", "echo", "/demo/numbers", "--count", "1", "--wait", "5", "--dds-config",
                      identity("onboard")},
                     &out, 20) == 0;
        },
        40))
        << out << read_file(onboard_.log_path);
  }
  void TearDown() override {
    if (onboard_.pid > 0) {
      kill(onboard_.pid, SIGINT);
      EXPECT_EQ(wait_exit(onboard_, 15), 0) << read_file(onboard_.log_path);
    }
  }
  std::string identity(const std::string& role) const { return dir_ + "/keys/" + role + ".xml"; }
  int goal_from(const std::string& role, const std::string& xyz, std::string* out) {
    std::vector<std::string> argv = {kestrel_bin(), "goal", xyz, "--timeout", "6"};
    if (!role.empty()) argv.insert(argv.end(), {"--dds-config", identity(role)});
    return run(argv, out, 30);
  }
  std::string dir_;
  Child onboard_;
};

TEST_F(SecureDomain, ParticipantWithoutIdentityCanNeitherReadNorInjectAGoal) {
  std::string out;
  // The plain loopback config of the test environment: no identity at all.
  EXPECT_NE(run({kestrel_bin(), "topic", "echo", "/demo/numbers", "--count", "1", "--wait", "5"}, &out, 20), 0)
      << out;
  EXPECT_TRUE(contains(out, "no publisher")) << out;
  EXPECT_NE(goal_from("", "1,2,3", &out), 0) << out;
  EXPECT_FALSE(contains(read_file(onboard_.log_path), "new goal")) << read_file(onboard_.log_path);
}

// A key store made by someone else's `kestrel security init`: a valid certificate and signed
// permissions, but from a CA the vehicle does not trust. Authentication fails in the handshake.
TEST_F(SecureDomain, IdentityFromAnotherCaCanNeitherReadNorInjectAGoal) {
  std::string out;
  ASSERT_EQ(run({kestrel_bin(), "security", "init", dir_ + "/foreign", "--base", "config/cyclonedds/loopback.xml"},
                &out, 60),
            0)
      << out;
  const std::string foreign = dir_ + "/foreign/ground-operator.xml";
  EXPECT_NE(run({kestrel_bin(), "topic", "echo", "/demo/numbers", "--count", "1", "--wait", "5", "--dds-config",
                 foreign},
                &out, 20),
            0)
      << out;
  EXPECT_NE(run({kestrel_bin(), "goal", "1,2,3", "--timeout", "6", "--dds-config", foreign}, &out, 30), 0) << out;
  EXPECT_FALSE(contains(read_file(onboard_.log_path), "new goal")) << read_file(onboard_.log_path);
}

// The viewer edits its grant in the signed permissions document to allow publishing goals. The
// signature no longer verifies against the permissions CA, so the participant is not created.
TEST_F(SecureDomain, ViewerWithForgedPermissionsCannotInjectAGoal) {
  std::string signed_doc = read_file(dir_ + "/keys/permissions.p7s");
  const size_t grant = signed_doc.find("CN=ground-viewer");
  ASSERT_NE(grant, std::string::npos);
  const std::string subscribe = "<subscribe>";
  const size_t at = signed_doc.find(subscribe, grant);
  ASSERT_NE(at, std::string::npos);
  signed_doc.insert(at, "<publish><topics><topic>rt/goal_pose</topic></topics></publish>\n        ");
  write_file(dir_ + "/forged.p7s", signed_doc);
  std::string config = read_file(identity("ground-viewer"));
  const std::string open_tag = "<Permissions>file:", close_tag = "</Permissions>";
  const size_t from = config.find(open_tag), to = config.find(close_tag);
  ASSERT_TRUE(from != std::string::npos && to != std::string::npos) << config;
  config.replace(from + open_tag.size(), to - from - open_tag.size(), dir_ + "/forged.p7s");
  write_file(dir_ + "/forged-viewer.xml", config);
  std::string out;
  std::vector<std::string> argv = {kestrel_bin(), "goal", "1,2,3", "--timeout", "6", "--dds-config",
                                   dir_ + "/forged-viewer.xml"};
  EXPECT_NE(run(argv, &out, 30), 0) << out;
  EXPECT_TRUE(contains(out, "signature failure")) << "refused for another reason: " << out;
  EXPECT_FALSE(contains(read_file(onboard_.log_path), "new goal")) << read_file(onboard_.log_path);
}

TEST_F(SecureDomain, ViewerReadsEverythingButItsGoalIsRefused) {
  std::string out;
  EXPECT_EQ(run({kestrel_bin(), "topic", "echo", "/demo/numbers", "--count", "2", "--wait", "10", "--dds-config",
                 identity("ground-viewer")},
                &out, 30),
            0)
      << out;
  EXPECT_TRUE(contains(out, "sequence_number")) << out;
  EXPECT_NE(goal_from("ground-viewer", "1,2,3", &out), 0) << out;
  EXPECT_TRUE(contains(out, "Not Allowed By Security")) << out;
  EXPECT_FALSE(contains(read_file(onboard_.log_path), "new goal")) << read_file(onboard_.log_path);
}

TEST_F(SecureDomain, OperatorGoalReachesThePlanner) {
  std::string out;
  EXPECT_EQ(goal_from("ground-operator", "4,5,6", &out), 0) << out;
  EXPECT_TRUE(eventually([&] { return contains(read_file(onboard_.log_path), "new goal"); }, 10))
      << read_file(onboard_.log_path);
}

}  // namespace
}  // namespace kestrel::test
