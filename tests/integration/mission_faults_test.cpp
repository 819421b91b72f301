// Faults during the multi-process DDS mission (config/mission_multi_process.yaml, ci_iron_tank,
// lockstep), one run:
//  1. SIGKILL of the mapper process mid-mission: the supervisor restarts it (after a 4 s back-off,
//     so the outage outlasts the vehicle's 3 s plan timeout), the mapper continues from its last
//     atomic autosave, the planner resynchronises on the new session's snapshot and replans, and
//     meanwhile the vehicle's watchdog commands hover steps (zero /cmd_vel), never an old path.
//  2. SIGSTOP of the planner process (4 s): the supervisor reports the stalled component from its
//     missing heartbeat within 1 s, in its log and its /kestrel/stats status; after SIGCONT the
//     heartbeat is reported back and the flight resumes.
//  3. SIGKILL of the planner, the VO and the depth process in turn: each is restarted, the planner
//     resynchronises on the mapper's snapshot, the VO continues from its saved pose (state_path)
//     instead of jumping back to initial_pose, and the vehicle never flies meanwhile.
// The mission must still pass. Measured intervals are printed (wall clock, loaded machine).
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/msgs.h"
#include "kestrel/rt/subscription.h"
#include "mission_util.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

using PoseMsg = geometry_msgs_msg_dds__PoseStamped_;
using TwistMsg = geometry_msgs_msg_dds__TwistStamped_;
using StatsMsg = kestrel_msg_dds__ComponentStats_;
using OdomMsg = nav_msgs_msg_dds__Odometry_;

// What the vehicle does, seen over DDS: its poses and its commands, with arrival times.
struct VehicleWatch {
  rt::Context context;
  rt::Strand strand{"watch", context.participant()};
  std::mutex mutex;
  std::vector<std::pair<double, Eigen::Vector3d>> poses;
  std::vector<std::pair<double, double>> commands;  // (arrival, |v|)
  std::vector<std::pair<double, std::string>> supervisor_statuses;  // (arrival, status)
  std::vector<std::pair<double, Eigen::Vector3d>> estimates;        // (arrival, /odom position)
  std::unique_ptr<rt::Subscription<PoseMsg>> pose_sub;
  std::unique_ptr<rt::Subscription<TwistMsg>> cmd_sub;
  std::unique_ptr<rt::Subscription<StatsMsg>> stats_sub;
  std::unique_ptr<rt::Subscription<OdomMsg>> odom_sub;

  VehicleWatch() {
    pose_sub = std::make_unique<rt::Subscription<PoseMsg>>(
        context, "rt/sim/vehicle_pose", rt::Qos::state(), &strand, [this](const rt::MessagePtr<PoseMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          poses.emplace_back(wall_s(), rt::to_isometry(m->pose, "pose").translation());
        });
    cmd_sub = std::make_unique<rt::Subscription<TwistMsg>>(
        context, "rt/cmd_vel", rt::Qos::state(), &strand, [this](const rt::MessagePtr<TwistMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          const Eigen::Vector3d v(m->twist.linear.x, m->twist.linear.y, m->twist.linear.z);
          commands.emplace_back(wall_s(), v.norm());
        });
    stats_sub = std::make_unique<rt::Subscription<StatsMsg>>(
        context, "rt/kestrel/stats", rt::Qos::keep_all(), &strand, [this](const rt::MessagePtr<StatsMsg>& m) {
          if (rt::get_string(m->component) != "supervisor") return;
          std::lock_guard<std::mutex> lock(mutex);
          supervisor_statuses.emplace_back(wall_s(), rt::get_string(m->status));
        });
    odom_sub = std::make_unique<rt::Subscription<OdomMsg>>(
        context, "rt/odom", rt::Qos::state(), &strand, [this](const rt::MessagePtr<OdomMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          estimates.emplace_back(wall_s(), rt::to_isometry(m->pose.pose, "odom").translation());
        });
    pose_sub->base().set_enabled(true);
    cmd_sub->base().set_enabled(true);
    stats_sub->base().set_enabled(true);
    odom_sub->base().set_enabled(true);
  }
  Eigen::Vector3d last_estimate() {
    std::lock_guard<std::mutex> lock(mutex);
    return estimates.empty() ? Eigen::Vector3d::Zero() : estimates.back().second;
  }
  size_t estimate_count_after(double t) {
    std::lock_guard<std::mutex> lock(mutex);
    return std::count_if(estimates.begin(), estimates.end(), [t](const auto& e) { return e.first > t; });
  }
  Eigen::Vector3d first_estimate_after(double t) {
    std::lock_guard<std::mutex> lock(mutex);
    for (const auto& [at, p] : estimates)
      if (at > t) return p;
    return Eigen::Vector3d::Constant(1e9);
  }
  // First supervisor status after t that contains `text` (-1: none).
  double supervisor_said_after(double t, const std::string& text) {
    std::lock_guard<std::mutex> lock(mutex);
    for (const auto& [at, status] : supervisor_statuses)
      if (at > t && status.find(text) != std::string::npos) return at;
    return -1;
  }
  size_t pose_count() {
    std::lock_guard<std::mutex> lock(mutex);
    return poses.size();
  }
  // First time after t at which a non-zero command was sent (-1: none yet).
  double first_motion_after(double t) {
    std::lock_guard<std::mutex> lock(mutex);
    for (const auto& [at, v] : commands)
      if (at > t && v > 1e-6) return at;
    return -1;
  }
  // Largest commanded speed in (t0, t1) and how many commands fell in it.
  std::pair<double, int> max_command(double t0, double t1) {
    std::lock_guard<std::mutex> lock(mutex);
    double m = 0;
    int n = 0;
    for (const auto& [at, v] : commands)
      if (at > t0 && at < t1) m = std::max(m, v), ++n;
    return {m, n};
  }
  // The commands of an outage (t0 = the fault, t1 = flying again). The first may still fly the
  // plan of a frame that was processed before the fault (it was in flight when the process died);
  // after the watchdog's first hover (a zero command) nothing but hover is allowed until t1.
  struct Outage {
    int commands = 0, hovers = 0, flown_before_hover = 0;
    double max_after_first_hover = 0;
  };
  Outage outage(double t0, double t1) {
    std::lock_guard<std::mutex> lock(mutex);
    Outage o;
    for (const auto& [at, v] : commands) {
      if (at <= t0 || at >= t1) continue;
      ++o.commands;
      if (v <= 1e-6) ++o.hovers;
      else if (o.hovers == 0) ++o.flown_before_hover;
      else o.max_after_first_hover = std::max(o.max_after_first_hover, v);
    }
    return o;
  }
};

pid_t child_pid(const std::string& launch, const std::string& process) {
  const auto pids = find_processes({"launch", launch, "--process", process});
  return pids.size() == 1 ? pids[0] : -1;
}

bool wait_poses(VehicleWatch& w, size_t n, double timeout_s) {
  return eventually([&] { return w.pose_count() >= n; }, timeout_s);
}

TEST(MissionFaults, MapperKillAndPlannerStallDuringTheMission) {
  if (!std::ifstream("config/missions/ci_iron_tank.yaml")) GTEST_SKIP() << "run from the repository root";
  const std::string dir = mission_tmpdir("faults");
  const std::string out = dir + "/out";
  const std::string autosave = out + "/map_autosave.ot";
  const std::string launch = mission_launch_file(
      "mission_multi_process.yaml", dir, "launch.yaml", out,
      {{"publish_octomap_full: false, match_timeout_s: 10}",
        "publish_octomap_full: false, match_timeout_s: 10, autosave_path: " + autosave +
            ", autosave_period_s: 0.3, load_path: " + autosave + "}"},
       {"plan_timeout_s: 10", "plan_timeout_s: 3"},
       {"name: mapping\n    restart: on-failure\n    restart_backoff_s: 0.2",
        "name: mapping\n    restart: on-failure\n    restart_backoff_s: 4.0"},
       {"qos: state}  # the world's start", "qos: state, state_path: " + out + "/vo_state.txt}  # the world's start"}});
  std::filesystem::create_directories(out);
  VehicleWatch watch;
  Child c = spawn({kestrel_bin(), "launch", launch}, dir + "/launch.log");

  // --- 1. SIGKILL the mapper after ~2.5 s of flight --------------------------------------------
  ASSERT_TRUE(wait_poses(watch, 25, 300)) << read_file(c.log_path).substr(0, 20000);
  ASSERT_TRUE(std::filesystem::exists(autosave)) << "no autosave yet";
  const pid_t mapper = child_pid(launch, "mapping");
  ASSERT_GT(mapper, 0);
  const size_t log_before_kill = read_file(c.log_path).size();
  const double t_kill = wall_s();
  ASSERT_EQ(kill(mapper, SIGKILL), 0);
  const double t_restart = wait_for_log(c.log_path, "restarted process 'mapping'", 30, log_before_kill);
  const double t_loaded = wait_for_log(c.log_path, "continuing map " + autosave, 60, log_before_kill);
  const double t_snapshot = wait_for_log(c.log_path, "loaded snapshot session", 60, log_before_kill);
  ASSERT_GT(t_restart, 0) << read_file(c.log_path).substr(log_before_kill);
  ASSERT_GT(t_loaded, 0) << "the restarted mapper did not load its autosave";
  ASSERT_GT(t_snapshot, 0) << "the planner did not resynchronise";
  ASSERT_TRUE(eventually([&] { return watch.first_motion_after(t_snapshot) > 0; }, 60));
  const double t_resume = watch.first_motion_after(t_snapshot);
  // Between the kill and the first plan after the resynchronisation the vehicle only hovered.
  const auto kill_outage = watch.outage(t_kill, t_resume);
  std::printf("[ SIGKILL mapper ] restarted after %.2f s, autosave loaded after %.2f s, planner resynced "
              "after %.2f s, vehicle moving again after %.2f s; %d commands meanwhile (%d hover, %d in flight "
              "at the kill), max after the first hover %.3f m/s\n",
              t_restart - t_kill, t_loaded - t_kill, t_snapshot - t_kill, t_resume - t_kill, kill_outage.commands,
              kill_outage.hovers, kill_outage.flown_before_hover, kill_outage.max_after_first_hover);
  // In lockstep a vehicle waiting for a plan does not step (sim time stops); a wait longer than
  // plan_timeout_s is a zero-command hover step. The 4 s back-off makes the outage outlast the
  // 3 s timeout, so the watchdog must have commanded hover, and nothing else.
  EXPECT_GE(kill_outage.hovers, 1) << "the watchdog never commanded a hover step during the outage";
  EXPECT_LE(kill_outage.flown_before_hover, 1) << "more than the one step in flight at the kill";
  EXPECT_EQ(kill_outage.max_after_first_hover, 0.0) << "the vehicle flew during the outage";

  // --- 2. SIGSTOP the planner for 4 s (> the vehicle's 3 s plan timeout) -----------------------------------------------------------
  const size_t n_now = watch.pose_count();
  ASSERT_TRUE(wait_poses(watch, n_now + 15, 300));
  const pid_t planner = child_pid(launch, "planning");
  ASSERT_GT(planner, 0);
  const size_t log_before_stop = read_file(c.log_path).size();
  const double t_stop = wall_s();
  ASSERT_EQ(kill(planner, SIGSTOP), 0);
  const double t_detect =
      wait_for_log(c.log_path, "heartbeat lost: component 'dstar_planner'", 10, log_before_stop);
  std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, t_stop + 4.0 - wall_s())));
  const double t_cont = wall_s();
  ASSERT_EQ(kill(planner, SIGCONT), 0);
  const double t_back = wait_for_log(c.log_path, "heartbeat back: component 'dstar_planner'", 10, log_before_stop);
  const auto [max_v_stop, n_stop] = watch.max_command(t_stop + 0.05, t_cont);
  const double t_status = watch.supervisor_said_after(t_stop, "stalled: dstar_planner (planning)");
  std::printf("[ SIGSTOP planner ] stall logged after %.2f s and in the supervisor's status after %.2f s, "
              "heartbeat back %.2f s after SIGCONT; %d commands while stopped, max %.3f m/s\n",
              t_detect - t_stop, t_status - t_stop, t_back - t_cont, n_stop, max_v_stop);
  ASSERT_GT(t_detect, 0) << read_file(c.log_path).substr(log_before_stop);
  EXPECT_LT(t_detect - t_stop, 1.0) << "the stall must be detected within 1 s (heartbeat_timeout_s 0.75)";
  EXPECT_GT(t_status, 0) << "the supervisor's /kestrel/stats status never named the stalled planner";
  EXPECT_GT(t_back, 0);
  EXPECT_EQ(max_v_stop, 0.0) << "the vehicle flew on an old plan while the planner was stopped";

  // --- 3. SIGKILL of the planner, the VO and the depth process, one after the other --------------
  struct Victim {
    const char* process;
    std::string recovered_log;  // what the restarted process (or its peer) logs once it has caught up
  };
  const Victim victims[] = {{"planning", "loaded snapshot session"},
                            {"odometry", "restarted: continuing from the saved pose"},
                            {"depth", "restarted process 'depth'"}};
  for (const Victim& v : victims) {
    const size_t n_before = watch.pose_count();
    ASSERT_TRUE(wait_poses(watch, n_before + 10, 300)) << v.process;
    const Eigen::Vector3d before = watch.last_estimate();
    const pid_t pid = child_pid(launch, v.process);
    ASSERT_GT(pid, 0) << v.process;
    const size_t log_at = read_file(c.log_path).size();
    const double t0 = wall_s();
    ASSERT_EQ(kill(pid, SIGKILL), 0);
    const double t_up = wait_for_log(c.log_path, std::string("restarted process '") + v.process + "'", 30, log_at);
    const double t_caught_up = wait_for_log(c.log_path, v.recovered_log, 60, log_at);
    ASSERT_GT(t_up, 0) << v.process << read_file(c.log_path).substr(log_at);
    ASSERT_GT(t_caught_up, 0) << v.process << read_file(c.log_path).substr(log_at);
    ASSERT_TRUE(eventually([&] { return watch.first_motion_after(t_caught_up) > 0; }, 60)) << v.process;
    const double t_moving = watch.first_motion_after(t_caught_up);
    const auto o = watch.outage(t0, t_moving);
    // The first estimate after the restart continues the trajectory (no jump to initial_pose).
    ASSERT_TRUE(eventually([&] { return watch.estimate_count_after(t_moving) > 0; }, 30)) << v.process;
    const double jump = (watch.first_estimate_after(t_caught_up) - before).norm();
    std::printf("[ SIGKILL %s ] restarted after %.2f s, caught up after %.2f s, moving again after %.2f s; "
                "%d commands meanwhile (%d hover, %d in flight at the kill), max after the first hover %.3f m/s; "
                "estimate moved %.2f m across the restart\n",
                v.process, t_up - t0, t_caught_up - t0, t_moving - t0, o.commands, o.hovers, o.flown_before_hover,
                o.max_after_first_hover, jump);
    EXPECT_LE(o.flown_before_hover, 1) << "more than the one step in flight when " << v.process << " died";
    EXPECT_EQ(o.max_after_first_hover, 0.0) << "the vehicle flew while " << v.process << " was down";
    // At most a few camera periods at <= 1.5 m/s; a VO restarted at initial_pose jumps metres.
    EXPECT_LT(jump, 0.6) << v.process;
  }

  // --- the mission completes ----------------------------------------------------------------------
  EXPECT_EQ(wait_exit(c, 900), 0);
  const nlohmann::json r = read_report(out);
  std::printf("%s\n", r.dump().substr(0, 3000).c_str());
  EXPECT_TRUE(r.value("reached_goal", false));
  EXPECT_TRUE(r.value("passed", false)) << r.value("failure", std::string("?"));
  EXPECT_GE(r.value("stale_steps", 0), 2);  // the mapper outage and the 4 s stop each outlast the 3 s plan timeout
  EXPECT_GE(n_stop, 1);
}

}  // namespace
}  // namespace kestrel::test
