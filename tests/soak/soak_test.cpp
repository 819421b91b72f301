// Real-time soak (issue 11 item 4): tests/soak/launch/soak_pipeline.yaml (sim_camera at 20 Hz on
// the wall clock flying a closed loop, stereo_depth, stereo_odometry, octomap_mapper, dstar_planner,
// one process each) runs for $KESTREL_SOAK_MINUTES (default 10) while this process watches it as
// an ordinary DDS subscriber and through /proc:
//   - RSS of every process every few seconds: growth after the warm-up must stay below 5 %;
//   - reliable topics lose nothing: /map/delta sequence numbers without gaps, /planner/status
//     replan counter without jumps, one /planner/path per status;
//   - latency stays stable: per-minute medians of image stamp -> /odom, -> /map/delta and
//     -> /planner/status arrival (all arrivals timed here, one clock), last minute vs the first
//     minute after warm-up;
//   - frames published vs processed per minute (best-effort frames may be dropped by design, but
//     every stage must keep processing every minute), the components' own stage timings;
//   - no process restarts or exits.
// Samples go to $KESTREL_BINARY_DIR/soak/ (rss.csv, stats.csv, minutes.csv, summary.json); a
// summary table is printed. Any breach fails the test.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <unordered_map>

#include "kestrel/common/error.h"
#include "kestrel/rt/clock.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

using OdomMsg = nav_msgs_msg_dds__Odometry_;
using DeltaMsg = kestrel_msg_dds__OctreeDelta_;
using StatusMsg = kestrel_msg_dds__PlannerStatus_;
using PathMsg = nav_msgs_msg_dds__Path_;
using StatsMsg = kestrel_msg_dds__ComponentStats_;
using GoalMsg = geometry_msgs_msg_dds__PoseStamped_;

constexpr double kMaxRssGrowth = 0.05;        // fraction, after warm-up
constexpr double kLatencyGrowthFactor = 2.0;  // last-minute median <= factor * first + slack
constexpr double kLatencySlackMs = 50.0;      // absorbs the shared machine's scheduling noise
constexpr double kRssPeriodS = 2.0;
constexpr double kGoalPeriodS = 30.0;

const char* const kLaunch = "tests/soak/launch/soak_pipeline.yaml";
const std::vector<std::string> kProcesses = {"camera", "depth", "vo", "mapper", "planner"};
// The stage of each component whose per-minute median is reported (all stages go to stats.csv).
const std::map<std::string, std::string> kMainStage = {{"sim_camera", "render"},
                                                       {"stereo_depth", "total"},
                                                       {"stereo_odometry", "total"},
                                                       {"octomap_mapper", "total"},
                                                       {"dstar_planner", "replan"}};

double mono_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

// Positive number from the environment, or `fallback` when unset; anything else is an InputError.
double env_seconds_or_minutes(const char* name, double fallback, double max_value) {
  const char* text = std::getenv(name);
  if (!text || !*text) return fallback;
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !std::isfinite(v) || v <= 0 || v > max_value)
    throw InputError(std::string("$") + name, name,
                     std::string("'") + text + "' is not a number in (0, " + std::to_string(max_value) + "]");
  return v;
}

long rss_kb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::strtol(line.c_str() + 6, nullptr, 10);
  return -1;  // the process is gone
}

struct Arrival {
  double t;  // mono_s() of arrival
  double latency_ms;  // image stamp's ground-truth arrival -> this arrival; NaN when unmatched
};

struct StatsSample {
  double t;
  std::string component;
  double cpu_percent;
  uint64_t rss_bytes;
  std::string stage;
  uint64_t count;
  double last_ms;
};

// Everything seen over DDS, with arrival times on this process' monotonic clock.
class Watch {
 public:
  Watch() {
    gt_sub_ = std::make_unique<rt::Subscription<OdomMsg>>(
        context_, "rt/sim/ground_truth", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<OdomMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          const double t = mono_s();
          frame_arrival_[rt::to_ns(m->header.stamp)] = t;
          frames_.push_back(t);
          // The image->output latency stays far below this; older stamps are never looked up.
          if (frame_arrival_.size() > 4000) prune_frames(t - 60.0);
        });
    odom_sub_ = std::make_unique<rt::Subscription<OdomMsg>>(
        context_, "rt/odom", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<OdomMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          odom_.push_back(arrival(rt::to_ns(m->header.stamp)));
        });
    // Like the planner's reader: reliable, transient-local (the mapper's writer keeps a bounded
    // history, so a slow reader loses deltas instead of blocking the mapper — what is checked here).
    delta_sub_ = std::make_unique<rt::Subscription<DeltaMsg>>(
        context_, "rt/map/delta", rt::Qos::log(), &strand_, [this](const rt::MessagePtr<DeltaMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          deltas_.push_back(arrival(rt::to_ns(m->header.stamp)));
          auto [it, fresh] = delta_last_.try_emplace(m->session, m->sequence_number);
          if (!fresh) {
            if (m->sequence_number != it->second + 1) {
              ++delta_gaps_;
              gap_log_ << "delta session " << m->session << ": " << it->second << " -> " << m->sequence_number << "\n";
            }
            it->second = m->sequence_number;
          }
        });
    status_sub_ = std::make_unique<rt::Subscription<StatusMsg>>(
        context_, "rt/planner/status", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<StatusMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          status_.push_back(arrival(rt::to_ns(m->source_stamp)));
          // Every successful replan publishes one status with the incremented counter, every other
          // status repeats it: a jump of more than one is a lost status.
          if (status_count_ > 0 && (m->replans < last_replans_ || m->replans > last_replans_ + 1)) {
            ++status_gaps_;
            gap_log_ << "planner replans " << last_replans_ << " -> " << m->replans << "\n";
          }
          const int64_t stamp = rt::to_ns(m->header.stamp);
          if (status_count_ > 0 && stamp < last_status_stamp_) ++status_out_of_order_;
          last_status_stamp_ = stamp;
          last_replans_ = m->replans;
          ++status_count_;
          ++status_codes_[m->status];
        });
    path_sub_ = std::make_unique<rt::Subscription<PathMsg>>(
        context_, "rt/planner/path", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<PathMsg>&) {
          std::lock_guard<std::mutex> lock(mutex_);
          ++path_count_;
        });
    stats_sub_ = std::make_unique<rt::Subscription<StatsMsg>>(
        context_, "rt/kestrel/stats", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<StatsMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          const double t = mono_s();
          const std::string component = rt::get_string(m->component);
          for (uint32_t i = 0; i < m->timings._length; ++i) {
            const auto& s = m->timings._buffer[i];
            stats_.push_back({t, component, m->cpu_percent, m->rss_bytes, rt::get_string(s.name), s.count, s.last_ms});
          }
        });
    goal_pub_ = std::make_unique<rt::Publisher<GoalMsg>>(context_, "rt/goal_pose", rt::Qos::events());
  }

  void publish_goal(const Eigen::Vector3d& g) {
    auto msg = rt::make_message<GoalMsg>();
    // Stamp 0: the planner's source_stamp is the newest of map, odometry and goal stamps, and it
    // must stay an image stamp for the latency measurement.
    rt::fill_header(msg->header, 0, "map");
    msg->pose.position.x = g.x();
    msg->pose.position.y = g.y();
    msg->pose.position.z = g.z();
    msg->pose.orientation.w = 1.0;
    goal_pub_->publish(msg);
  }
  bool goal_matched() const { return goal_pub_->remote_subscribers() > 0; }

  std::mutex mutex_;  // guards everything below
  std::vector<double> frames_;
  std::vector<Arrival> odom_, deltas_, status_;
  std::vector<StatsSample> stats_;
  std::map<uint64_t, uint64_t> delta_last_;  // session -> last sequence
  uint64_t delta_gaps_ = 0, status_gaps_ = 0, status_out_of_order_ = 0, status_count_ = 0, path_count_ = 0;
  uint64_t last_replans_ = 0;
  int64_t last_status_stamp_ = 0;
  std::map<int, uint64_t> status_codes_;
  std::ostringstream gap_log_;

 private:
  Arrival arrival(int64_t image_stamp_ns) {
    const double t = mono_s();
    const auto it = frame_arrival_.find(image_stamp_ns);
    return {t, it == frame_arrival_.end() ? NAN : 1e3 * (t - it->second)};
  }
  void prune_frames(double before) {
    for (auto it = frame_arrival_.begin(); it != frame_arrival_.end();)
      it = it->second < before ? frame_arrival_.erase(it) : std::next(it);
  }

  rt::Context context_;
  rt::Strand strand_{"soak_watch", context_.participant()};
  std::unordered_map<int64_t, double> frame_arrival_;
  std::unique_ptr<rt::Subscription<OdomMsg>> gt_sub_, odom_sub_;
  std::unique_ptr<rt::Subscription<DeltaMsg>> delta_sub_;
  std::unique_ptr<rt::Subscription<StatusMsg>> status_sub_;
  std::unique_ptr<rt::Subscription<PathMsg>> path_sub_;
  std::unique_ptr<rt::Subscription<StatsMsg>> stats_sub_;
  std::unique_ptr<rt::Publisher<GoalMsg>> goal_pub_;
};

struct RssSample {
  double t;
  std::string process;
  pid_t pid;
  long kb;
};

// Per-minute figures (bucket [t0 + i*len, t0 + (i+1)*len)).
struct Minute {
  int frames = 0, depth = 0, vo = 0, deltas = 0, statuses = 0;
  double odom_ms = NAN, delta_ms = NAN, plan_ms = NAN;
  std::map<std::string, double> stage_ms;  // component -> median last_ms of its main stage
};

int bucket_of(double t, double t0, double len, int n) {
  const int b = static_cast<int>(std::floor((t - t0) / len));
  return b >= 0 && b < n ? b : -1;
}

std::vector<Minute> per_minute(Watch& w, double t0, double len, int n) {
  std::vector<Minute> m(n);
  std::vector<std::vector<double>> odom(n), delta(n), plan(n);
  std::vector<std::map<std::string, std::vector<double>>> stage(n);
  std::vector<std::map<std::string, std::pair<uint64_t, uint64_t>>> count_range(n);  // first, last count
  std::lock_guard<std::mutex> lock(w.mutex_);
  for (double t : w.frames_)
    if (int b = bucket_of(t, t0, len, n); b >= 0) ++m[b].frames;
  auto collect = [&](const std::vector<Arrival>& arrivals, std::vector<std::vector<double>>& lat, int Minute::*count) {
    for (const Arrival& a : arrivals) {
      const int b = bucket_of(a.t, t0, len, n);
      if (b < 0) continue;
      ++(m[b].*count);
      if (std::isfinite(a.latency_ms)) lat[b].push_back(a.latency_ms);
    }
  };
  collect(w.odom_, odom, &Minute::vo);
  collect(w.deltas_, delta, &Minute::deltas);
  collect(w.status_, plan, &Minute::statuses);
  for (const StatsSample& s : w.stats_) {
    const int b = bucket_of(s.t, t0, len, n);
    const auto main = kMainStage.find(s.component);
    if (b < 0 || main == kMainStage.end() || main->second != s.stage) continue;
    if (s.count > 0) stage[b][s.component].push_back(s.last_ms);
    auto [it, fresh] = count_range[b].try_emplace(s.component, s.count, s.count);
    if (!fresh) it->second.second = s.count;
  }
  for (int b = 0; b < n; ++b) {
    m[b].odom_ms = median(odom[b]);
    m[b].delta_ms = median(delta[b]);
    m[b].plan_ms = median(plan[b]);
    for (auto& [c, v] : stage[b]) m[b].stage_ms[c] = median(v);
    // Frames stereo_depth processed: its stage counter advanced by this much within the minute
    // (stats arrive once a second, so up to one second's frames fall into the next minute).
    if (auto it = count_range[b].find("stereo_depth"); it != count_range[b].end())
      m[b].depth = static_cast<int>(it->second.second - it->second.first);
  }
  return m;
}

std::string fmt_ms(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, std::isfinite(v) ? "%.1f" : "-", v);
  return buf;
}

TEST(Soak, RealTimePipelineKeepsMemoryLatencyAndReliableTopicsSteady) {
  if (!std::ifstream(kLaunch) || !std::ifstream("tests/soak/launch/soak_loop.yaml"))
    GTEST_SKIP() << "run from the repository root";
  const double minutes = env_seconds_or_minutes("KESTREL_SOAK_MINUTES", 10.0, 20.0);
  const double run_s = 60.0 * minutes;
  // The brief's warm-up: the first 2 minutes of a 10-minute run, i.e. 20 %.
  const double warmup_s = env_seconds_or_minutes("KESTREL_SOAK_WARMUP_S", 0.2 * run_s, run_s * 0.8);
  const double window_s = std::max(10.0, 0.1 * run_s);  // RSS is compared as medians over windows this long
  const char* bin_env = std::getenv("KESTREL_BINARY_DIR");
  const std::string out_dir = std::string(bin_env ? bin_env : "build") + "/soak";
  std::filesystem::create_directories(out_dir);
  const std::string launch_path = std::filesystem::absolute(kLaunch).string();

  Watch watch;
  Child launch = spawn({kestrel_bin(), "launch", launch_path}, out_dir + "/launch.log");
  std::map<std::string, pid_t> pids;
  ASSERT_TRUE(eventually(
      [&] {
        for (const std::string& p : kProcesses) {
          const auto found = find_processes({"launch", launch_path, "--process " + p + " "});
          if (found.size() != 1) return false;
          pids[p] = found[0];
        }
        return true;
      },
      60))
      << read_file(launch.log_path).substr(0, 20000);
  pids["supervisor"] = launch.pid;
  // Start the clock when the pipeline runs end to end: the first plan answering an image.
  ASSERT_TRUE(eventually([&] { return watch.goal_matched(); }, 60)) << "planner never matched /goal_pose";
  const std::vector<Eigen::Vector3d> goals = {{19.0, 9.0, 3.0}, {1.0, 1.0, 1.5}};
  watch.publish_goal(goals[0]);
  ASSERT_TRUE(eventually(
      [&] {
        std::lock_guard<std::mutex> lock(watch.mutex_);
        return !watch.status_.empty() && std::isfinite(watch.status_.back().latency_ms);
      },
      120))
      << "no plan answering an image stamp\n" << read_file(launch.log_path).substr(0, 20000);

  std::printf("[ soak ] %.1f min at 20 Hz (320x240), warm-up %.0f s, RSS windows %.0f s, samples in %s\n", minutes,
              warmup_s, window_s, out_dir.c_str());
  std::fflush(stdout);
  const double t0 = mono_s();
  std::vector<RssSample> rss;
  std::vector<std::string> pid_changes;
  size_t goal_index = 0;
  double next_goal = t0 + kGoalPeriodS, next_rss = t0, next_progress = t0 + 60;
  bool launch_died = false;
  while (mono_s() < t0 + run_s) {
    const double t = mono_s();
    if (t >= next_rss) {
      for (const auto& [name, pid] : pids) rss.push_back({t - t0, name, pid, rss_kb(pid)});
      for (const std::string& p : kProcesses) {
        const auto found = find_processes({"launch", launch_path, "--process " + p + " "});
        if (found.size() != 1 || found[0] != pids[p])
          pid_changes.push_back(p + " at " + std::to_string(t - t0) + " s");
      }
      next_rss += kRssPeriodS;
    }
    if (t >= next_goal) {
      watch.publish_goal(goals[++goal_index % goals.size()]);
      next_goal += kGoalPeriodS;
    }
    if (t >= next_progress) {
      std::printf("[ soak ] %.0f s\n", t - t0);
      std::fflush(stdout);
      next_progress += 60;
    }
    if (kill(launch.pid, 0) != 0 || rss_kb(launch.pid) < 0) {
      launch_died = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  const double t_end = mono_s();
  ASSERT_FALSE(launch_died) << "the launch exited during the soak\n" << read_file(launch.log_path).substr(0, 20000);
  ASSERT_EQ(kill(launch.pid, SIGINT), 0);
  const int exit_code = wait_exit(launch, 60);
  // Everything published before SIGINT has arrived (reliable topics) once the writers are gone.
  std::this_thread::sleep_for(std::chrono::seconds(1));

  // ---- per process RSS ---------------------------------------------------------------------------
  std::ofstream rss_csv(out_dir + "/rss.csv");
  rss_csv << "t_s,process,pid,rss_kb\n";
  for (const RssSample& s : rss) rss_csv << s.t << ',' << s.process << ',' << s.pid << ',' << s.kb << '\n';
  nlohmann::json summary = {{"minutes", minutes}, {"warmup_s", warmup_s}, {"window_s", window_s},
                            {"resolution", "320x240"}, {"rate_hz", 20}, {"launch_exit_code", exit_code}};
  std::printf("\n%-11s %8s %12s %12s %12s %8s\n", "process", "pid", "warm-up kB", "final kB", "max kB", "growth");
  for (const auto& [name, pid] : pids) {
    std::vector<double> base, last;
    double max_kb = 0;
    for (const RssSample& s : rss) {
      if (s.process != name || s.kb < 0) continue;
      if (s.t >= warmup_s && s.t < warmup_s + window_s) base.push_back(s.kb);
      if (s.t >= run_s - window_s) last.push_back(s.kb);
      if (s.t >= warmup_s) max_kb = std::max<double>(max_kb, s.kb);
    }
    const double b = median(base), f = median(last);
    const double growth = (f - b) / b;
    std::printf("%-11s %8d %12.0f %12.0f %12.0f %7.2f%%\n", name.c_str(), pid, b, f, max_kb, 100 * growth);
    summary["rss"][name] = {{"pid", pid}, {"warmup_kb", b}, {"final_kb", f}, {"max_kb", max_kb}, {"growth", growth}};
    EXPECT_TRUE(std::isfinite(growth)) << name << ": no RSS samples in the windows";
    EXPECT_LT(growth, kMaxRssGrowth) << name << " RSS grew from " << b << " kB to " << f << " kB after warm-up";
  }

  // ---- per minute ---------------------------------------------------------------------------------
  const int n_min = std::max(1, static_cast<int>(std::floor(minutes)));
  const double bucket_s = run_s / n_min;
  const std::vector<Minute> per = per_minute(watch, t0, bucket_s, n_min);
  std::ofstream min_csv(out_dir + "/minutes.csv");
  min_csv << "minute,frames_published,depth_processed,odom,deltas,statuses,image_to_odom_ms,image_to_delta_ms,"
             "image_to_plan_ms";
  for (const auto& [c, stage] : kMainStage) min_csv << ',' << c << '_' << stage << "_ms";
  min_csv << '\n';
  std::printf("\n%-4s %7s %7s %7s %7s %7s %9s %9s %9s |", "min", "frames", "depth", "odom", "deltas", "status",
              "img>odom", "img>delta", "img>plan");
  for (const auto& [c, stage] : kMainStage) std::printf(" %s.%s", c.c_str(), stage.c_str());
  std::printf("  (latency/stage: median ms)\n");
  for (int i = 0; i < n_min; ++i) {
    const Minute& m = per[i];
    min_csv << i << ',' << m.frames << ',' << m.depth << ',' << m.vo << ',' << m.deltas << ',' << m.statuses << ','
            << m.odom_ms << ',' << m.delta_ms << ',' << m.plan_ms;
    std::printf("%-4d %7d %7d %7d %7d %7d %9s %9s %9s |", i, m.frames, m.depth, m.vo, m.deltas, m.statuses,
                fmt_ms(m.odom_ms).c_str(), fmt_ms(m.delta_ms).c_str(), fmt_ms(m.plan_ms).c_str());
    nlohmann::json jm = {{"frames_published", m.frames}, {"depth_processed", m.depth}, {"odom", m.vo},
                         {"deltas", m.deltas}, {"statuses", m.statuses}, {"image_to_odom_ms", m.odom_ms},
                         {"image_to_delta_ms", m.delta_ms}, {"image_to_plan_ms", m.plan_ms}};
    for (const auto& [c, stage] : kMainStage) {
      const auto it = m.stage_ms.find(c);
      const double v = it == m.stage_ms.end() ? NAN : it->second;
      min_csv << ',' << v;
      std::printf(" %*s", static_cast<int>(c.size() + stage.size() + 1), fmt_ms(v).c_str());
      jm["stage_ms"][c + "." + stage] = v;
    }
    min_csv << '\n';
    std::printf("\n");
    summary["per_minute"].push_back(jm);
    // Best-effort frames may be dropped, but every stage keeps working every minute.
    EXPECT_GT(m.frames, 0) << "minute " << i << ": no frames published";
    EXPECT_GT(m.depth, 0) << "minute " << i << ": stereo_depth processed nothing";
    EXPECT_GT(m.vo, 0) << "minute " << i << ": no /odom";
    EXPECT_GT(m.deltas, 0) << "minute " << i << ": no /map/delta";
    EXPECT_GT(m.statuses, 0) << "minute " << i << ": no /planner/status";
  }

  // ---- latency stability: the first whole minute after warm-up vs the last ----------------------
  const int first = std::min(n_min - 1, static_cast<int>(std::ceil(warmup_s / bucket_s)));
  const int last = n_min - 1;
  const std::vector<std::pair<std::string, double Minute::*>> latencies = {
      {"image_to_odom_ms", &Minute::odom_ms}, {"image_to_delta_ms", &Minute::delta_ms},
      {"image_to_plan_ms", &Minute::plan_ms}};
  std::printf("\nlatency (median ms), minute %d vs minute %d:", first, last);
  for (const auto& [name, field] : latencies) {
    const double a = per[first].*field, b = per[last].*field;
    std::printf("  %s %s -> %s", name.c_str(), fmt_ms(a).c_str(), fmt_ms(b).c_str());
    summary["latency"][name] = {{"first_minute", first}, {"first_ms", a}, {"last_ms", b}};
    EXPECT_TRUE(std::isfinite(a) && std::isfinite(b)) << name << ": no matched samples";
    EXPECT_LE(b, kLatencyGrowthFactor * a + kLatencySlackMs) << name << " grew from " << a << " to " << b << " ms";
  }
  std::printf("\n");

  // ---- reliable topics, processes ---------------------------------------------------------------
  {
    std::lock_guard<std::mutex> lock(watch.mutex_);
    std::ofstream stats_csv(out_dir + "/stats.csv");
    stats_csv << "t_s,component,stage,count,last_ms,cpu_percent,rss_bytes\n";
    for (const StatsSample& s : watch.stats_)
      stats_csv << s.t - t0 << ',' << s.component << ',' << s.stage << ',' << s.count << ',' << s.last_ms << ','
                << s.cpu_percent << ',' << s.rss_bytes << '\n';
    uint64_t deltas = 0;
    for (const auto& [session, seq] : watch.delta_last_) deltas = std::max(deltas, seq);
    summary["reliable"] = {{"delta_sessions", watch.delta_last_.size()}, {"delta_last_sequence", deltas},
                           {"delta_received", watch.deltas_.size()}, {"delta_gaps", watch.delta_gaps_},
                           {"status_received", watch.status_count_}, {"status_gaps", watch.status_gaps_},
                           {"status_out_of_order", watch.status_out_of_order_}, {"paths_received", watch.path_count_},
                           {"replans", watch.last_replans_}};
    for (const auto& [code, n] : watch.status_codes_) summary["reliable"]["status_codes"][std::to_string(code)] = n;
    std::printf("reliable: /map/delta %zu received, sequence 1..%llu, %zu session(s), %llu gaps; /planner/status "
                "%llu received (%llu replans), %llu gaps, %llu out of order; /planner/path %llu\n",
                watch.deltas_.size(), static_cast<unsigned long long>(deltas), watch.delta_last_.size(),
                static_cast<unsigned long long>(watch.delta_gaps_),
                static_cast<unsigned long long>(watch.status_count_),
                static_cast<unsigned long long>(watch.last_replans_),
                static_cast<unsigned long long>(watch.status_gaps_),
                static_cast<unsigned long long>(watch.status_out_of_order_),
                static_cast<unsigned long long>(watch.path_count_));
    EXPECT_EQ(watch.delta_gaps_, 0u) << watch.gap_log_.str();
    EXPECT_EQ(watch.delta_last_.size(), 1u) << "the mapper restarted or rebuilt its map";
    EXPECT_EQ(watch.status_gaps_, 0u) << watch.gap_log_.str();
    EXPECT_EQ(watch.status_out_of_order_, 0u);
    EXPECT_EQ(watch.path_count_, watch.status_count_) << "one path is published with every status";
  }
  summary["pid_changes"] = pid_changes;
  EXPECT_TRUE(pid_changes.empty()) << "process restarted or vanished: " << pid_changes.front();
  EXPECT_EQ(exit_code, 0) << read_file(launch.log_path).substr(0, 20000);
  summary["duration_s"] = t_end - t0;
  std::ofstream(out_dir + "/summary.json") << summary.dump(2) << '\n';
  std::printf("summary: %s/summary.json\n", out_dir.c_str());
}

}  // namespace
}  // namespace kestrel::test
