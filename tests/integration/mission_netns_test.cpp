// The DDS mission across two "hosts": two network namespaces joined by a veth pair, made and torn
// down by this test (root and `ip` required, else skipped). Host A (the vehicle: camera,
// stereo_depth, stereo_odometry, vehicle_sim) and host B (mapper, planner) each run their own
// supervised `kestrel launch` process group, with Cyclone bound to the veth interface. Mid-mission
// the link is taken down for 5 s: the vehicle must hover (stale plan watchdog), both sides must
// recover when it comes back, and the mission must still pass.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <thread>

#include "mission_util.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

// Keeps the processes named `keep` of a launch file's `processes:` list (blocks "  - name: X").
std::string keep_processes(const std::string& text, const std::vector<std::string>& keep) {
  const size_t start = text.find("processes:\n");
  if (start == std::string::npos) return text;
  std::string out = text.substr(0, start + 11);
  size_t pos = start + 11;
  while (pos < text.size()) {
    size_t next = text.find("\n  - name: ", pos);
    const size_t end = next == std::string::npos ? text.size() : next + 1;
    const std::string block = text.substr(pos, end - pos);
    const std::string name = block.substr(10, block.find('\n') - 10);  // after "  - name: "
    if (std::find(keep.begin(), keep.end(), name) != keep.end()) out += block;
    pos = end;
  }
  return out;
}

int sh(const std::vector<std::string>& argv, std::string* out = nullptr) {
  std::string ignored;
  return run(argv, out ? out : &ignored, 30);
}

class NetnsPair {
 public:
  explicit NetnsPair(const std::string& tag) {
    a_ = "kh7a" + tag;
    b_ = "kh7b" + tag;
    va_ = "va" + tag;
    vb_ = "vb" + tag;
    ok_ = sh({"/usr/sbin/ip", "netns", "add", a_}, &error_) == 0 && sh({"/usr/sbin/ip", "netns", "add", b_}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "link", "add", va_, "type", "veth", "peer", "name", vb_}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "link", "set", va_, "netns", a_}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "link", "set", vb_, "netns", b_}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "-n", a_, "addr", "add", "10.231.7.1/24", "dev", va_}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "-n", b_, "addr", "add", "10.231.7.2/24", "dev", vb_}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "-n", a_, "link", "set", "lo", "up"}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "-n", b_, "link", "set", "lo", "up"}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "-n", a_, "link", "set", va_, "up"}, &error_) == 0 &&
          sh({"/usr/sbin/ip", "-n", b_, "link", "set", vb_, "up"}, &error_) == 0;
  }
  ~NetnsPair() {
    sh({"/usr/sbin/ip", "netns", "del", a_});  // deleting a namespace deletes its veth end (and the pair)
    sh({"/usr/sbin/ip", "netns", "del", b_});
  }
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }
  const std::string& a() const { return a_; }
  const std::string& b() const { return b_; }
  const std::string& va() const { return va_; }
  const std::string& vb() const { return vb_; }
  int link_a(bool up) { return sh({"/usr/sbin/ip", "-n", a_, "link", "set", va_, up ? "up" : "down"}); }

 private:
  std::string a_, b_, va_, vb_, error_;
  bool ok_ = false;
};

std::string cyclone_xml(const std::string& interface, const std::string& peer) {
  return "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface name=\"" + interface +
         "\"/></Interfaces></General><Discovery><Peers><Peer address=\"" + peer +
         "\"/><Peer address=\"localhost\"/></Peers><ParticipantIndex>auto</ParticipantIndex>"
         "<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>\n";
}

TEST(MissionNetns, TwoHostsWithANetworkCut) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root to create network namespaces";
  if (!std::ifstream("/usr/sbin/ip")) GTEST_SKIP() << "needs iproute2 (/usr/sbin/ip)";
  if (!std::ifstream("config/missions/ci_iron_tank.yaml")) GTEST_SKIP() << "run from the repository root";
  NetnsPair ns(std::to_string(getpid() % 100000));
  if (!ns.ok()) GTEST_SKIP() << "cannot create network namespaces here: " << ns.error();

  const std::string dir = mission_tmpdir("netns");
  const std::string out = dir + "/out";
  write_file(dir + "/a.xml", cyclone_xml(ns.va(), "10.231.7.2"));
  write_file(dir + "/b.xml", cyclone_xml(ns.vb(), "10.231.7.1"));
  const std::vector<std::pair<std::string, std::string>> edits = {{"plan_timeout_s: 10", "plan_timeout_s: 3"}};
  const std::string a_all = mission_launch_file("mission_multi_process.yaml", dir, "all_a.yaml", out, edits, dir + "/a.xml");
  const std::string b_all = mission_launch_file("mission_multi_process.yaml", dir, "all_b.yaml", out, edits, dir + "/b.xml");
  write_file(dir + "/host_a.yaml", keep_processes(read_file(a_all), {"camera", "depth", "odometry", "vehicle"}));
  write_file(dir + "/host_b.yaml", keep_processes(read_file(b_all), {"mapping", "planning"}));

  Child b = spawn({"/usr/sbin/ip", "netns", "exec", ns.b(), kestrel_bin(), "launch", dir + "/host_b.yaml"}, dir + "/host_b.log");
  Child a = spawn({"/usr/sbin/ip", "netns", "exec", ns.a(), kestrel_bin(), "launch", dir + "/host_a.yaml"}, dir + "/host_a.log");

  // Take-off needs every component of both hosts (vehicle_sim waits for their heartbeats).
  const double t_takeoff = wait_for_log(a.log_path, "pipeline ready: take-off", 120);
  ASSERT_GT(t_takeoff, 0) << read_file(a.log_path).substr(0, 20000) << read_file(b.log_path).substr(0, 20000);
  std::this_thread::sleep_for(std::chrono::seconds(6));
  const size_t log_a = read_file(a.log_path).size();
  ASSERT_EQ(ns.link_a(false), 0);
  const double t_down = wall_s();
  std::this_thread::sleep_for(std::chrono::seconds(5));
  ASSERT_EQ(ns.link_a(true), 0);
  const double t_up = wall_s();
  const double t_hover = wait_for_log(a.log_path, "hovering (", 1, log_a);
  const double t_back = wait_for_log(a.log_path, "plan back after", 120, log_a);
  std::printf("[ netns cut ] link down %.2f s; vehicle hovering %s; plans back %.2f s after the link came up\n",
              t_up - t_down, t_hover > 0 ? "yes" : "no", t_back - t_up);
  EXPECT_GT(t_hover, 0) << "the vehicle did not hover while the link was down";
  EXPECT_GT(t_back, 0) << read_file(a.log_path).substr(log_a);

  EXPECT_EQ(wait_exit(a, 900), 0) << read_file(a.log_path).substr(0, 20000);
  kill(b.pid, SIGINT);
  EXPECT_EQ(wait_exit(b, 30), 0);
  const nlohmann::json r = read_report(out);
  std::printf("%s\n", r.dump().substr(0, 3000).c_str());
  EXPECT_TRUE(r.value("reached_goal", false));
  EXPECT_TRUE(r.value("passed", false)) << r.value("failure", std::string("?"));
  EXPECT_GE(r.value("stale_steps", 0), 1);
}

}  // namespace
}  // namespace kestrel::test
