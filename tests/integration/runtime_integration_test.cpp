// The runtime end to end: real kestrel processes, real DDS on loopback.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <sstream>
#include <thread>

#include "process_util.h"

namespace kestrel::test {
namespace {

std::string expected_values(int count, int factor) {
  std::ostringstream os;
  for (int i = 1; i <= count; ++i) os << i * factor << '\n';
  return os.str();
}

// The pipeline source -> relay -> sink, either all in one process or one per process.
std::string pipeline_yaml(bool split, int count, const std::string& out_file, const std::string& restart = "never") {
  const std::string source = "      - type: demo_source\n        name: source\n"
                             "        parameters: {rate_hz: 200, count: " + std::to_string(count) +
                             ", wait_for_subscribers: 1, qos: log}\n";
  const std::string relay = "      - type: demo_relay\n        name: relay\n"
                            "        parameters: {multiply: 7, hold_until_subscribed: true, qos: log}\n";
  const std::string sink = "      - type: demo_sink\n        name: sink\n        parameters: {expect: " +
                           std::to_string(count) + ", qos: log, output_file: \"" + out_file + "\"}\n";
  if (!split) return "processes:\n  - name: all\n    components:\n" + source + relay + sink;
  return "processes:\n"
         "  - name: camera\n    restart: " + restart + "\n    components:\n" + source +
         "  - name: compute\n    restart: " + restart + "\n    components:\n" + relay +
         "  - name: sink\n    required: true\n    components:\n" + sink;
}

TEST(Composition, OneProcessAndSplitProcessesDeliverTheSameMessagesInOrder) {
  const std::string dir = test_dir("it");
  for (bool split : {false, true}) {
    const std::string out = dir + (split ? "/split.txt" : "/one.txt");
    const std::string launch = dir + (split ? "/split.yaml" : "/one.yaml");
    write_file(launch, pipeline_yaml(split, 300, out));
    std::string log;
    const int code = run({kestrel_bin(), "launch", launch}, &log, 90);
    EXPECT_EQ(code, 0) << log;
    EXPECT_EQ(read_file(out), expected_values(300, 7)) << (split ? "split" : "one process") << "\n" << log;
  }
}

TEST(Composition, PlainCSubscriberBuiltFromIdlOnlyReceivesKestrelTopics) {
  const std::string dir = test_dir("it");
  write_file(dir + "/l.yaml", pipeline_yaml(true, 0, dir + "/unused.txt"));
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/l.yaml"}, dir + "/launch.log");
  std::string out;
  const int code = run({bin_dir() + "/kestrel_c_listener", std::getenv("KESTREL_DOMAIN_ID"), "5", "30"}, &out, 40);
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 10), 0) << read_file(dir + "/launch.log");
  ASSERT_EQ(code, 0) << out;
  std::istringstream lines(out);
  uint64_t v = 0, n = 0;
  while (lines >> v) {
    EXPECT_EQ(v % 7, 0u) << "relayed values are multiples of 7";
    ++n;
  }
  EXPECT_GE(n, 5u);
}

TEST(Supervisor, RestartsAKilledChildAndStopsEverythingOnSigint) {
  const std::string dir = test_dir("it");
  write_file(dir + "/l.yaml", pipeline_yaml(true, 0, dir + "/unused.txt", "on-failure"));
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/l.yaml"}, dir + "/launch.log");
  const std::vector<std::string> needle = {dir + "/l.yaml", "--process", "compute"};
  ASSERT_TRUE(eventually([&] { return find_processes(needle).size() == 1; }, 20)) << read_file(launcher.log_path);
  const pid_t first = find_processes(needle)[0];
  kill(first, SIGKILL);
  ASSERT_TRUE(eventually(
      [&] {
        const auto p = find_processes(needle);
        return p.size() == 1 && p[0] != first;
      },
      20))
      << read_file(launcher.log_path);
  EXPECT_NE(read_file(launcher.log_path).find("restarted process 'compute'"), std::string::npos);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const auto t0 = std::chrono::steady_clock::now();
  kill(launcher.pid, SIGINT);
  const int code = wait_exit(launcher, 10);
  const double stop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(code, 0) << read_file(launcher.log_path);
  EXPECT_LT(stop_s, 5.0);
  EXPECT_TRUE(find_processes({dir + "/l.yaml"}).empty()) << "children must be gone";
}

TEST(Supervisor, NonZeroExitWhenAChildFailsBeyondItsPolicy) {
  const std::string dir = test_dir("it");
  write_file(dir + "/l.yaml", pipeline_yaml(true, 0, dir + "/unused.txt", "never"));
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/l.yaml"}, dir + "/launch.log");
  const std::vector<std::string> needle = {dir + "/l.yaml", "--process", "compute"};
  ASSERT_TRUE(eventually([&] { return find_processes(needle).size() == 1; }, 20));
  kill(find_processes(needle)[0], SIGKILL);
  EXPECT_EQ(wait_exit(launcher, 15), 1) << read_file(launcher.log_path);
}

struct BadConfig {
  const char* name;
  const char* yaml;
  const char* expect;  // substring of the one-line error
};

class MalformedConfig : public ::testing::TestWithParam<BadConfig> {};

TEST_P(MalformedConfig, ExitsNonZeroNamingFileLineAndKey) {
  const std::string dir = test_dir("it");
  const std::string path = dir + "/" + GetParam().name + ".yaml";
  write_file(path, GetParam().yaml);
  std::string out;
  const int code = run({kestrel_bin(), "launch", path}, &out, 20);
  EXPECT_EQ(code, 3) << out;
  EXPECT_NE(out.find(path + ":"), std::string::npos) << out;
  EXPECT_NE(out.find(GetParam().expect), std::string::npos) << out;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, MalformedConfig,
    ::testing::Values(
        BadConfig{"syntax", "processes:\n  - name: a\n    components: [\n", "YAML syntax error"},
        BadConfig{"unknown_component",
                  "processes:\n  - name: a\n    components:\n      - type: no_such_thing\n",
                  ":4: processes[0].components[0].type: unknown component type 'no_such_thing'"},
        BadConfig{"unknown_parameter",
                  "processes:\n  - name: a\n    components:\n      - type: demo_source\n"
                  "        parameters:\n          rate_hzz: 3\n",
                  ":6: processes[0].components[0].parameters.rate_hzz: unknown parameter"},
        BadConfig{"wrong_type",
                  "processes:\n  - name: a\n    components:\n      - type: demo_source\n"
                  "        parameters: {rate_hz: fast}\n",
                  ":5: processes[0].components[0].parameters.rate_hz: expected a number, got 'fast'"},
        BadConfig{"out_of_range",
                  "processes:\n  - name: a\n    components:\n      - type: demo_source\n"
                  "        parameters: {rate_hz: -5}\n",
                  "rate_hz: value -5 out of range"},
        BadConfig{"unknown_top_level_key", "processes:\n  - name: a\n    components:\n      - type: demo_sink\n"
                                           "prosesses: []\n",
                  ":5: prosesses: unknown parameter"}),
    [](const ::testing::TestParamInfo<BadConfig>& info) { return info.param.name; });

TEST(TopicCli, ListEchoAndHzSeeARunningPipeline) {
  const std::string dir = test_dir("it");
  write_file(dir + "/l.yaml", pipeline_yaml(true, 0, dir + "/unused.txt"));
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/l.yaml"}, dir + "/launch.log");
  std::string list;
  ASSERT_TRUE(eventually(
      [&] {
        run({kestrel_bin(), "topic", "list"}, &list, 20);
        return list.find("rt/demo/relayed") != std::string::npos;
      },
      20))
      << list;
  EXPECT_NE(list.find("rt/kestrel/stats"), std::string::npos);
  std::string echo;
  EXPECT_EQ(run({kestrel_bin(), "topic", "echo", "/demo/relayed", "--count", "3"}, &echo, 30), 0) << echo;
  EXPECT_NE(echo.find("sequence_number:"), std::string::npos) << echo;
  std::string hz;
  EXPECT_EQ(run({kestrel_bin(), "topic", "hz", "demo/numbers", "--duration", "3", "--json"}, &hz, 30), 0) << hz;
  const auto pos = hz.find("\"rate_hz\": ");
  ASSERT_NE(pos, std::string::npos) << hz;
  const double rate = std::atof(hz.c_str() + pos + 11);
  EXPECT_NEAR(rate, 200.0, 40.0) << hz;
  std::string missing;
  EXPECT_NE(run({kestrel_bin(), "topic", "echo", "/no/such/topic", "--wait", "1"}, &missing, 20), 0);
  EXPECT_NE(missing.find("no publisher of 'rt/no/such/topic'"), std::string::npos) << missing;
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 10), 0);
}

TEST(TypeSafety, APeerWithTheWrongTypeIsReportedLoudly) {
  const std::string dir = test_dir("it");
  write_file(dir + "/good.yaml", pipeline_yaml(false, 0, dir + "/unused.txt"));
  write_file(dir + "/rogue.yaml",
             "processes:\n  - name: rogue\n    components:\n      - type: demo_pose_source\n"
             "        parameters: {topic: demo/numbers}\n");
  Child good = spawn({kestrel_bin(), "launch", dir + "/good.yaml"}, dir + "/good.log");
  Child rogue = spawn({kestrel_bin(), "launch", dir + "/rogue.yaml"}, dir + "/rogue.log");
  const bool reported = eventually(
      [&] {
        return read_file(good.log_path).find("type mismatch on topic 'rt/demo/numbers'") != std::string::npos &&
               read_file(rogue.log_path).find("type mismatch on topic 'rt/demo/numbers'") != std::string::npos;
      },
      20);
  kill(good.pid, SIGINT);
  kill(rogue.pid, SIGINT);
  wait_exit(good, 10);
  wait_exit(rogue, 10);
  EXPECT_TRUE(reported) << read_file(good.log_path) << "\n----\n" << read_file(rogue.log_path);
}

}  // namespace
}  // namespace kestrel::test
