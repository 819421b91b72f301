// Real-time soak (issue 11 item 4): tests/soak/launch/soak_pipeline.yaml, thesis experiment 1 with
// the vehicle flying (sim_camera at 20 Hz on the wall clock rendering at vehicle_sim's pose,
// stereo_depth, stereo_odometry, octomap_mapper, dstar_planner, vehicle_sim following the
// planner's path; one process each), runs for $KESTREL_SOAK_MINUTES (default 10) while this process
// watches it as an ordinary DDS subscriber and through /proc:
//   - RSS of every process every few seconds: growth after the warm-up must stay below 5 %;
//   - reliable topics lose nothing: /map/delta sequence numbers without gaps, /planner/status
//     replan counter without jumps, one /planner/path per status;
//   - latency stays stable: per-minute median and p95 of image stamp -> /odom, -> /map/delta and
//     -> /planner/status arrival (all arrivals timed here, one clock), last minute vs the first
//     minute after warm-up;
//   - the camera rate actually achieved, frames published vs processed per minute (best-effort
//     frames may be dropped by design, but every stage must keep processing every minute), the
//     components' own stage timings;
//   - the vehicle keeps flying: distance flown, goals reached and hover share (zero /cmd_vel) per
//     minute, clearance of the true pose to the world's surfaces (no collision), VO drift;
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
#include "kestrel/common/parameters.h"
#include "kestrel/rt/clock.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "kestrel/stereo_sim/world.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

using OdomMsg = nav_msgs_msg_dds__Odometry_;
using DeltaMsg = kestrel_msg_dds__OctreeDelta_;
using StatusMsg = kestrel_msg_dds__PlannerStatus_;
using PathMsg = nav_msgs_msg_dds__Path_;
using StatsMsg = kestrel_msg_dds__ComponentStats_;
using PoseMsg = geometry_msgs_msg_dds__PoseStamped_;
using TwistMsg = geometry_msgs_msg_dds__TwistStamped_;

constexpr double kMaxRssGrowth = 0.05;        // fraction, after warm-up
constexpr double kLatencyGrowthFactor = 2.0;  // last-minute median <= factor * first + slack
constexpr double kLatencySlackMs = 50.0;      // absorbs the shared machine's scheduling noise
constexpr double kRssPeriodS = 2.0;
constexpr double kMinCameraRateHz = 19.0;     // asked 20 Hz; the idle 10-minute run achieved 20.0
// The vehicle cruises at 1 m/s; less than this per minute means it hovered most of the minute
// (watchdog) or stopped (out of legs, mission ended).
constexpr double kMinFlownPerMinuteM = 10.0;
// soak_mission.yaml has legs for ~12.8 minutes of flight, start-up included.
constexpr double kMaxMinutes = 12.0;

const char* const kLaunch = "tests/soak/launch/soak_pipeline.yaml";
const char* const kMission = "tests/soak/launch/soak_mission.yaml";
const char* const kWorld = "experiment1";  // as sim_camera's `world` in kLaunch
const std::vector<std::string> kProcesses = {"camera", "depth", "vo", "mapper", "planner", "vehicle"};
// The stage of each component whose per-minute median is reported (all stages go to stats.csv).
const std::map<std::string, std::string> kMainStage = {{"sim_camera", "render"},
                                                       {"stereo_depth", "total"},
                                                       {"stereo_odometry", "total"},
                                                       {"octomap_mapper", "total"},
                                                       {"dstar_planner", "replan"}};

double mono_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// q-quantile (nearest rank) of v; NaN when empty.
double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}
double median(std::vector<double> v) { return quantile(std::move(v), 0.5); }

// Positive number from the environment, or `fallback` when unset; anything else is an InputError.
double env_positive(const char* name, double fallback, double max_value) {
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

// A sample of a position in the map frame (m) at arrival time t (mono_s()).
struct Position {
  double t;
  Eigen::Vector3d p_map;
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

// The nearest surface of the world to p: its signed distance (m) and name ("ground" or the object).
std::pair<double, std::string> nearest_surface(const sim::World& world, const Eigen::Vector3d& p) {
  double best = world.ground_material() >= 0 ? p.z() - world.ground_height() : INFINITY;
  std::string name = "ground";
  for (const sim::Primitive& prim : world.static_primitives()) {
    const double d = sim::signed_distance(prim, p);
    if (d >= best) continue;
    best = d;
    name = prim.object >= 0 ? world.objects()[prim.object].name : "primitive";
  }
  return {best, name};
}

// Closest distance (m) from p to the polyline `path`, and the index of the segment's start.
std::pair<double, size_t> distance_to_path(const std::vector<Eigen::Vector3d>& path, const Eigen::Vector3d& p) {
  if (path.empty()) return {INFINITY, 0};
  double best = (path[0] - p).norm();
  size_t at = 0;
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const Eigen::Vector3d d = path[i + 1] - path[i];
    const double len2 = d.squaredNorm();
    const double u = len2 > 0 ? std::clamp((p - path[i]).dot(d) / len2, 0.0, 1.0) : 0.0;
    const double dist = (path[i] + u * d - p).norm();
    if (dist < best) best = dist, at = i;
  }
  return {best, at};
}

// The state of the loop at the lowest clearance of one close pass (the true position closer than
// the logging threshold to a surface), to tell a bad map/plan from a follower leaving a good path.
struct ClearanceEvent {
  double t = 0;                // mono_s() of the lowest point
  double start_t = 0, end_t = 0;  // the pass: first and last sample below the threshold
  Eigen::Vector3d p_map = Eigen::Vector3d::Zero();
  double clearance_m = INFINITY;
  std::string surface;          // nearest surface
  int status = -1;              // last /planner/status code and its detail, age
  std::string status_detail;
  double status_age_s = NAN;
  double since_valid_s = NAN;   // time since the last PATH_VALID status
  size_t path_points = 0;       // the last NON-EMPTY /planner/path (what the vehicle may still fly)
  double path_age_s = NAN;
  double path_min_clearance_m = NAN;  // of the path's samples, to the true world
  std::string path_min_surface;
  double off_path_m = NAN;            // vehicle to that path
  double path_start_offset_m = NAN;   // vehicle to the path's first point (start of the plan)
  Eigen::Vector3d cmd = Eigen::Vector3d::Zero();  // last /cmd_vel linear, map frame
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();
};

// Everything seen over DDS, with arrival times on this process' monotonic clock.
class Watch {
 public:
  // Close passes are logged below $KESTREL_SOAK_CLEARANCE_LOG_M (default: the mission's pass limit).
  explicit Watch(const sim::World& world)
      : world_(world), log_below_m_(env_positive("KESTREL_SOAK_CLEARANCE_LOG_M", 1.0, 100.0)) {
    gt_sub_ = std::make_unique<rt::Subscription<OdomMsg>>(
        context_, "rt/sim/ground_truth", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<OdomMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          const double t = mono_s();
          frame_arrival_[rt::to_ns(m->header.stamp)] = {t, rt::to_isometry(m->pose.pose, "ground_truth").translation()};
          frames_.push_back(t);
          // The image->output latency stays far below this; older stamps are never looked up.
          if (frame_arrival_.size() > 4000) prune_frames(t - 60.0);
        });
    odom_sub_ = std::make_unique<rt::Subscription<OdomMsg>>(
        context_, "rt/odom", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<OdomMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          const int64_t stamp = rt::to_ns(m->header.stamp);
          odom_.push_back(arrival(stamp));
          // VO runs open loop here (nothing flies on it): its drift is reported, not checked.
          const auto gt = frame_arrival_.find(stamp);
          if (gt != frame_arrival_.end())
            vo_error_.push_back({odom_.back().t, rt::to_isometry(m->pose.pose, "odom").translation() - gt->second.p_map});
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
          last_status_ = m->status;
          last_status_detail_ = rt::get_string(m->detail);
          last_status_t_ = mono_s();
          if (m->status == kestrel_msg_PlannerStatus_Constants_PATH_VALID) last_valid_t_ = last_status_t_;
        });
    path_sub_ = std::make_unique<rt::Subscription<PathMsg>>(
        context_, "rt/planner/path", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<PathMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          ++path_count_;
          if (m->poses._length == 0) return;
          last_path_ = rt::path_points(*m, "planner/path");
          last_path_t_ = mono_s();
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
    // The vehicle's true pose (vehicle_sim integrates it at control_rate_hz and publishes every tick).
    vehicle_sub_ = std::make_unique<rt::Subscription<PoseMsg>>(
        context_, "rt/sim/vehicle_pose", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<PoseMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          const Eigen::Isometry3d T = rt::to_isometry(m->pose, "vehicle_pose");
          vehicle_.push_back({mono_s(), T.translation()});
          vehicle_yaw_.push_back(std::atan2(T.linear()(1, 0), T.linear()(0, 0)));
          track_clearance(vehicle_.back());
        });
    // vehicle_sim publishes the next goal when it reaches one: each sample is a goal reached.
    goal_sub_ = std::make_unique<rt::Subscription<PoseMsg>>(
        context_, "rt/goal_pose", rt::Qos::events(), &strand_, [this](const rt::MessagePtr<PoseMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          goals_.push_back({mono_s(), rt::to_isometry(m->pose, "goal_pose").translation()});
        });
    // A zero command is the watchdog's hover (no fresh plan or pose) or the planner holding.
    cmd_sub_ = std::make_unique<rt::Subscription<TwistMsg>>(
        context_, "rt/cmd_vel", rt::Qos::state(), &strand_, [this](const rt::MessagePtr<TwistMsg>& m) {
          std::lock_guard<std::mutex> lock(mutex_);
          const auto& v = m->twist.linear;
          cmds_.push_back({mono_s(), v.x == 0 && v.y == 0 && v.z == 0 && m->twist.angular.z == 0});
          last_cmd_ = Eigen::Vector3d(v.x, v.y, v.z);
        });
  }

  std::mutex mutex_;  // guards everything below
  std::vector<double> frames_;
  std::vector<Arrival> odom_, deltas_, status_;
  std::vector<Position> vo_error_;  // p_map = VO position - true position of the same stamp
  std::vector<Position> vehicle_, goals_;
  std::vector<double> vehicle_yaw_;  // rad about +z, one per vehicle_ sample
  std::vector<std::pair<double, bool>> cmds_;  // arrival, zero command
  std::vector<StatsSample> stats_;
  std::map<uint64_t, uint64_t> delta_last_;  // session -> last sequence
  uint64_t delta_gaps_ = 0, status_gaps_ = 0, status_out_of_order_ = 0, status_count_ = 0, path_count_ = 0;
  uint64_t last_replans_ = 0;
  int64_t last_status_stamp_ = 0;
  std::map<int, uint64_t> status_codes_;
  std::ostringstream gap_log_;
  std::vector<ClearanceEvent> close_passes_;  // closed passes below the logging threshold
  double log_below_m() const { return log_below_m_; }

  // Ends a pass still open at the end of the run.
  void close_open_pass() {
    if (in_pass_) close_passes_.push_back(pass_);
    in_pass_ = false;
  }

 private:
  void track_clearance(const Position& s) {
    const auto [clearance, surface] = nearest_surface(world_, s.p_map);
    if (clearance >= log_below_m_) {
      close_open_pass();
      return;
    }
    if (!in_pass_) {
      pass_ = ClearanceEvent{};
      pass_.start_t = s.t;
      in_pass_ = true;
    }
    pass_.end_t = s.t;
    if (clearance >= pass_.clearance_m) return;
    ClearanceEvent& e = pass_;
    e.t = s.t;
    e.p_map = s.p_map;
    e.clearance_m = clearance;
    e.surface = surface;
    e.status = last_status_;
    e.status_detail = last_status_detail_;
    e.status_age_s = s.t - last_status_t_;
    e.since_valid_s = s.t - last_valid_t_;
    e.path_points = last_path_.size();
    e.path_age_s = s.t - last_path_t_;
    e.path_min_clearance_m = INFINITY;
    for (const Eigen::Vector3d& q : last_path_) {
      const auto [c, name] = nearest_surface(world_, q);
      if (c < e.path_min_clearance_m) e.path_min_clearance_m = c, e.path_min_surface = name;
    }
    e.off_path_m = distance_to_path(last_path_, s.p_map).first;
    e.path_start_offset_m = last_path_.empty() ? NAN : (last_path_.front() - s.p_map).norm();
    e.cmd = last_cmd_;
    e.goal = goals_.empty() ? Eigen::Vector3d::Zero() : goals_.back().p_map;
  }

  Arrival arrival(int64_t image_stamp_ns) {
    const double t = mono_s();
    const auto it = frame_arrival_.find(image_stamp_ns);
    return {t, it == frame_arrival_.end() ? NAN : 1e3 * (t - it->second.t)};
  }
  void prune_frames(double before) {
    for (auto it = frame_arrival_.begin(); it != frame_arrival_.end();)
      it = it->second.t < before ? frame_arrival_.erase(it) : std::next(it);
  }

  const sim::World& world_;
  const double log_below_m_;
  bool in_pass_ = false;
  ClearanceEvent pass_;
  int last_status_ = -1;
  std::string last_status_detail_;
  double last_status_t_ = NAN, last_valid_t_ = NAN, last_path_t_ = NAN;
  std::vector<Eigen::Vector3d> last_path_;
  Eigen::Vector3d last_cmd_ = Eigen::Vector3d::Zero();

  rt::Context context_;
  rt::Strand strand_{"soak_watch", context_.participant()};
  std::unordered_map<int64_t, Position> frame_arrival_;  // image stamp -> ground-truth arrival, true position
  std::unique_ptr<rt::Subscription<OdomMsg>> gt_sub_, odom_sub_;
  std::unique_ptr<rt::Subscription<DeltaMsg>> delta_sub_;
  std::unique_ptr<rt::Subscription<StatusMsg>> status_sub_;
  std::unique_ptr<rt::Subscription<PathMsg>> path_sub_;
  std::unique_ptr<rt::Subscription<StatsMsg>> stats_sub_;
  std::unique_ptr<rt::Subscription<PoseMsg>> vehicle_sub_, goal_sub_;
  std::unique_ptr<rt::Subscription<TwistMsg>> cmd_sub_;
};

struct RssSample {
  double t;
  std::string process;
  pid_t pid;
  long kb;
};

// The measured latencies, each as median and p95 (ms).
struct Latency {
  double median = NAN, p95 = NAN;
};

// Per-minute figures (bucket [t0 + i*len, t0 + (i+1)*len)).
struct Minute {
  int frames = 0, depth = 0, vo = 0, deltas = 0, statuses = 0, goals = 0;
  double fps = NAN;
  Latency odom, delta, plan;
  double flown_m = 0;           // true path length flown in the minute
  double hover_share = NAN;     // zero /cmd_vel commands / all commands
  double min_clearance_m = NAN;  // true position to the nearest surface of the world
  double vo_drift_m = NAN;       // median |VO position - true position| of the minute's /odom
  std::map<std::string, double> stage_ms;  // component -> median last_ms of its main stage
};

int bucket_of(double t, double t0, double len, int n) {
  const int b = static_cast<int>(std::floor((t - t0) / len));
  return b >= 0 && b < n ? b : -1;
}

std::vector<Minute> per_minute(Watch& w, const sim::World& world, double t0, double len, int n) {
  std::vector<Minute> m(n);
  std::vector<std::vector<double>> odom(n), delta(n), plan(n), drift(n);
  std::vector<std::map<std::string, std::vector<double>>> stage(n);
  std::vector<std::map<std::string, std::pair<uint64_t, uint64_t>>> count_range(n);  // first, last count
  std::vector<int> cmds(n, 0), zero_cmds(n, 0);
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
  for (size_t i = 0; i < w.vehicle_.size(); ++i) {
    const int b = bucket_of(w.vehicle_[i].t, t0, len, n);
    if (b < 0) continue;
    if (i > 0) m[b].flown_m += (w.vehicle_[i].p_map - w.vehicle_[i - 1].p_map).norm();
    const double c = world.signed_distance(w.vehicle_[i].p_map);
    m[b].min_clearance_m = std::isfinite(m[b].min_clearance_m) ? std::min(m[b].min_clearance_m, c) : c;
  }
  for (const Position& g : w.goals_)
    if (int b = bucket_of(g.t, t0, len, n); b >= 0) ++m[b].goals;
  for (const auto& [t, zero] : w.cmds_)
    if (int b = bucket_of(t, t0, len, n); b >= 0) {
      ++cmds[b];
      zero_cmds[b] += zero;
    }
  for (const Position& e : w.vo_error_)
    if (int b = bucket_of(e.t, t0, len, n); b >= 0) drift[b].push_back(e.p_map.norm());
  for (int b = 0; b < n; ++b) {
    m[b].fps = m[b].frames / len;
    m[b].odom = {median(odom[b]), quantile(odom[b], 0.95)};
    m[b].delta = {median(delta[b]), quantile(delta[b], 0.95)};
    m[b].plan = {median(plan[b]), quantile(plan[b], 0.95)};
    m[b].vo_drift_m = median(drift[b]);
    if (cmds[b] > 0) m[b].hover_share = static_cast<double>(zero_cmds[b]) / cmds[b];
    for (auto& [c, v] : stage[b]) m[b].stage_ms[c] = median(v);
    // Frames stereo_depth processed: its stage counter advanced by this much within the minute
    // (stats arrive once a second, so up to one second's frames fall into the next minute).
    if (auto it = count_range[b].find("stereo_depth"); it != count_range[b].end())
      m[b].depth = static_cast<int>(it->second.second - it->second.first);
  }
  return m;
}

std::string fmt(double v, const char* format = "%.1f") {
  char buf[32];
  std::snprintf(buf, sizeof buf, std::isfinite(v) ? format : "-", v);
  return buf;
}
std::string fmt_latency(const Latency& l) { return fmt(l.median) + "/" + fmt(l.p95); }

// Entries into collision of the true trajectory: closer to a surface than the vehicle's radius,
// or below the ground.
int collisions(const std::vector<Position>& trajectory, const sim::World& world, double radius_m, double t0) {
  int n = 0;
  bool in = false;
  for (const Position& s : trajectory) {
    if (s.t < t0) continue;
    const bool hit = world.signed_distance(s.p_map) < radius_m || s.p_map.z() < world.ground_height();
    n += hit && !in;
    in = hit;
  }
  return n;
}

// Every close pass to clearance_passes.csv (times relative to t0), the worst ones on stdout. Call
// with watch.mutex_ held.
void write_close_passes(Watch& watch, double t0, const std::string& out_dir, nlohmann::json* summary) {
  watch.close_open_pass();
  std::vector<ClearanceEvent> passes = watch.close_passes_;
  std::ofstream csv(out_dir + "/clearance_passes.csv");
  csv << "t_s,start_s,end_s,x,y,z,clearance_m,surface,status,status_detail,status_age_s,since_valid_s,path_points,"
         "path_age_s,path_min_clearance_m,path_min_surface,off_path_m,path_start_offset_m,cmd_x,cmd_y,cmd_z,"
         "goal_x,goal_y,goal_z\n";
  for (const ClearanceEvent& e : passes)
    csv << e.t - t0 << ',' << e.start_t - t0 << ',' << e.end_t - t0 << ',' << e.p_map.x() << ',' << e.p_map.y()
        << ',' << e.p_map.z() << ',' << e.clearance_m << ',' << e.surface << ',' << e.status << ",\""
        << e.status_detail << "\"," << e.status_age_s << ',' << e.since_valid_s << ',' << e.path_points << ','
        << e.path_age_s << ',' << e.path_min_clearance_m << ',' << e.path_min_surface << ',' << e.off_path_m << ','
        << e.path_start_offset_m << ',' << e.cmd.x() << ',' << e.cmd.y() << ',' << e.cmd.z() << ','
        << e.goal.x() << ',' << e.goal.y() << ',' << e.goal.z() << '\n';
  std::sort(passes.begin(), passes.end(),
            [](const ClearanceEvent& a, const ClearanceEvent& b) { return a.clearance_m < b.clearance_m; });
  std::printf("close passes (true clearance < %.2f m): %zu; the lowest (all in %s/clearance_passes.csv):\n",
              watch.log_below_m(), passes.size(), out_dir.c_str());
  for (size_t i = 0; i < passes.size() && i < 8; ++i) {
    const ClearanceEvent& e = passes[i];
    std::printf("  t %.1f s (%.1f s below) at (%.2f, %.2f, %.2f): %.2f m to %s; status %d '%s' %.2f s old, "
                "last valid %.2f s ago; path %zu pts %.2f s old, its min clearance %.2f m (%s), vehicle %.2f m "
                "off it, %.2f m from its start; cmd (%.2f, %.2f, %.2f)\n",
                e.t - t0, e.end_t - e.start_t, e.p_map.x(), e.p_map.y(), e.p_map.z(), e.clearance_m,
                e.surface.c_str(), e.status, e.status_detail.c_str(), e.status_age_s, e.since_valid_s,
                e.path_points, e.path_age_s, e.path_min_clearance_m, e.path_min_surface.c_str(), e.off_path_m,
                e.path_start_offset_m, e.cmd.x(), e.cmd.y(), e.cmd.z());
  }
  (*summary)["flight"]["close_passes"] = passes.size();
}

// Lowest clearance (m, ground included) of the true trajectory once it has first been `limit_m`
// clear of every surface: the world starts the vehicle 0.5 m above the ground, so the take-off
// climb is necessarily closer than any sensible limit and says nothing about the planner or follower.
// A vehicle that never got that clear gets the lowest clearance of the whole flight.
double clearance_after_takeoff(const std::vector<Position>& trajectory, const sim::World& world, double limit_m,
                               double t0) {
  double lowest = INFINITY, lowest_overall = INFINITY;
  bool airborne = false;
  for (const Position& s : trajectory) {
    if (s.t < t0) continue;
    const double c = world.signed_distance(s.p_map);
    lowest_overall = std::min(lowest_overall, c);
    airborne = airborne || c >= limit_m;
    if (airborne) lowest = std::min(lowest, c);
  }
  return airborne ? lowest : lowest_overall;
}

TEST(Soak, RealTimeMissionKeepsMemoryLatencyAndReliableTopicsSteady) {
  if (!std::ifstream(kLaunch) || !std::ifstream(kMission)) GTEST_SKIP() << "run from the repository root";
  const double minutes = env_positive("KESTREL_SOAK_MINUTES", 10.0, kMaxMinutes);
  const double run_s = 60.0 * minutes;
  // The brief's warm-up: the first 2 minutes of a 10-minute run, i.e. 20 %.
  const double warmup_s = env_positive("KESTREL_SOAK_WARMUP_S", 0.2 * run_s, run_s * 0.8);
  const double window_s = std::max(10.0, 0.1 * run_s);  // RSS is compared as medians over windows this long
  const char* bin_env = std::getenv("KESTREL_BINARY_DIR");
  const std::string out_dir = std::string(bin_env ? bin_env : "build") + "/soak";
  std::filesystem::create_directories(out_dir);
  const std::string launch_path = std::filesystem::absolute(kLaunch).string();
  const sim::World world = sim::World::load(sim::resolve_world_path(kWorld));
  const Parameters mission = Parameters::from_file(kMission);
  const double vehicle_radius_m = mission.child("vehicle").get_double("radius_m", 0.35);
  // The mission's own pass limit (the in-process missions are held to it too).
  const double min_clearance_m = mission.child("pass").get_double("min_clearance_m", 1.0);

  Watch watch(world);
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
  // Start the clock when the mission runs end to end: the vehicle has taken off and a plan
  // answered an image.
  ASSERT_TRUE(eventually(
      [&] {
        std::lock_guard<std::mutex> lock(watch.mutex_);
        return !watch.vehicle_.empty() && !watch.status_.empty() && std::isfinite(watch.status_.back().latency_ms);
      },
      180))
      << "the vehicle never took off, or no plan answered an image stamp\n"
      << read_file(launch.log_path).substr(0, 20000);

  std::printf("[ soak ] %.1f min, camera asked for 20 Hz (320x240), vehicle_sim flying %s, warm-up %.0f s, "
              "RSS windows %.0f s, samples in %s\n",
              minutes, kMission, warmup_s, window_s, out_dir.c_str());
  std::fflush(stdout);
  const double t0 = mono_s();
  std::vector<RssSample> rss;
  std::vector<std::string> pid_changes;
  double next_rss = t0, next_progress = t0 + 60;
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
    if (t >= next_progress) {
      std::lock_guard<std::mutex> lock(watch.mutex_);
      std::printf("[ soak ] %.0f s: %zu frames, %zu goals sent by vehicle_sim\n", t - t0, watch.frames_.size(),
                  watch.goals_.size());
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
  const std::vector<Minute> per = per_minute(watch, world, t0, bucket_s, n_min);
  std::ofstream min_csv(out_dir + "/minutes.csv");
  min_csv << "minute,frames_published,camera_fps,depth_processed,odom,deltas,statuses,image_to_odom_ms,"
             "image_to_odom_p95_ms,image_to_delta_ms,image_to_delta_p95_ms,image_to_plan_ms,image_to_plan_p95_ms,"
             "flown_m,goals_reached,hover_share,min_clearance_m,vo_drift_m";
  for (const auto& [c, stage] : kMainStage) min_csv << ',' << c << '_' << stage << "_ms";
  min_csv << '\n';
  std::printf("\n%-4s %6s %5s %6s %6s %6s %6s %13s %13s %13s\n", "min", "frames", "fps", "depth", "odom", "deltas",
              "status", "img>odom", "img>delta", "img>plan");
  for (int i = 0; i < n_min; ++i) {
    const Minute& m = per[i];
    std::printf("%-4d %6d %5.1f %6d %6d %6d %6d %13s %13s %13s\n", i, m.frames, m.fps, m.depth, m.vo, m.deltas,
                m.statuses, fmt_latency(m.odom).c_str(), fmt_latency(m.delta).c_str(), fmt_latency(m.plan).c_str());
  }
  std::printf("(latency: median/p95 ms)\n\n%-4s %7s %5s %6s %9s %8s |", "min", "flown_m", "goals", "hover",
              "clear_m", "vo_drift");
  for (const auto& [c, stage] : kMainStage) std::printf(" %s.%s", c.c_str(), stage.c_str());
  std::printf("  (stage: median ms)\n");
  for (int i = 0; i < n_min; ++i) {
    const Minute& m = per[i];
    min_csv << i << ',' << m.frames << ',' << m.fps << ',' << m.depth << ',' << m.vo << ',' << m.deltas << ','
            << m.statuses << ',' << m.odom.median << ',' << m.odom.p95 << ',' << m.delta.median << ','
            << m.delta.p95 << ',' << m.plan.median << ',' << m.plan.p95 << ',' << m.flown_m << ',' << m.goals << ','
            << m.hover_share << ',' << m.min_clearance_m << ',' << m.vo_drift_m;
    std::printf("%-4d %7.1f %5d %5s%% %9s %8s |", i, m.flown_m, m.goals, fmt(100 * m.hover_share, "%.0f").c_str(),
                fmt(m.min_clearance_m, "%.2f").c_str(), fmt(m.vo_drift_m, "%.2f").c_str());
    nlohmann::json jm = {{"frames_published", m.frames}, {"camera_fps", m.fps}, {"depth_processed", m.depth},
                         {"odom", m.vo}, {"deltas", m.deltas}, {"statuses", m.statuses},
                         {"image_to_odom_ms", {{"median", m.odom.median}, {"p95", m.odom.p95}}},
                         {"image_to_delta_ms", {{"median", m.delta.median}, {"p95", m.delta.p95}}},
                         {"image_to_plan_ms", {{"median", m.plan.median}, {"p95", m.plan.p95}}},
                         {"flown_m", m.flown_m}, {"goals_reached", m.goals}, {"hover_share", m.hover_share},
                         {"min_clearance_m", m.min_clearance_m}, {"vo_drift_m", m.vo_drift_m}};
    for (const auto& [c, stage] : kMainStage) {
      const auto it = m.stage_ms.find(c);
      const double v = it == m.stage_ms.end() ? NAN : it->second;
      min_csv << ',' << v;
      std::printf(" %*s", static_cast<int>(c.size() + stage.size() + 1), fmt(v).c_str());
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
    EXPECT_GT(m.flown_m, kMinFlownPerMinuteM * bucket_s / 60.0)
        << "minute " << i << ": the vehicle was not flying (hover share " << m.hover_share << ")";
  }
  int frames_total = 0;
  for (const Minute& m : per) frames_total += m.frames;
  summary["camera_fps"] = frames_total / run_s;
  // A soak "at 20 Hz" must have had its 20 Hz: a camera that fell behind (an overloaded machine)
  // makes every other figure of the run meaningless, so it fails instead of passing quietly.
  EXPECT_GE(frames_total / run_s, kMinCameraRateHz) << "the camera did not keep its 20 Hz";

  // ---- the flight -------------------------------------------------------------------------------
  {
    std::lock_guard<std::mutex> lock(watch.mutex_);
    double flown = 0, clearance = INFINITY;
    for (const Minute& m : per) {
      flown += m.flown_m;
      if (std::isfinite(m.min_clearance_m)) clearance = std::min(clearance, m.min_clearance_m);
    }
    const int hits = collisions(watch.vehicle_, world, vehicle_radius_m, t0);
    const double airborne_clearance = clearance_after_takeoff(watch.vehicle_, world, min_clearance_m, t0);
    // The first goal is published at take-off, every other one when the previous was reached.
    const size_t reached = watch.goals_.empty() ? 0 : watch.goals_.size() - 1;
    summary["flight"] = {{"flown_m", flown}, {"goals_reached", reached}, {"min_clearance_m", clearance},
                         {"collisions", hits}, {"vehicle_radius_m", vehicle_radius_m},
                         {"min_clearance_after_takeoff_m", airborne_clearance}};
    std::printf("\nflight: %.0f m flown, %zu goals reached, min clearance %.2f m, %d collisions; camera %.1f "
                "frames/s over the run\n",
                flown, reached, clearance, hits, frames_total / run_s);
    write_close_passes(watch, t0, out_dir, &summary);
    // The true flight at 10 Hz (t, x, y, z, yaw): replayable offline (tests/soak/soak_map_test.cpp).
    std::ofstream traj(out_dir + "/trajectory.csv");
    traj << "t_s,x,y,z,yaw_rad\n";
    double next_t = -INFINITY;
    for (size_t i = 0; i < watch.vehicle_.size(); ++i) {
      const Position& s = watch.vehicle_[i];
      if (s.t < next_t) continue;
      next_t = s.t + 0.1;
      traj << s.t - t0 << ',' << s.p_map.x() << ',' << s.p_map.y() << ',' << s.p_map.z() << ','
           << watch.vehicle_yaw_[i] << '\n';
    }
    std::printf("min clearance after take-off %.2f m (limit: the mission's pass.min_clearance_m %.2f m)\n",
                airborne_clearance, min_clearance_m);
    EXPECT_EQ(hits, 0) << "the true trajectory came within " << vehicle_radius_m << " m of a surface";
    EXPECT_GE(airborne_clearance, min_clearance_m)
        << "after take-off the true trajectory came within " << airborne_clearance
        << " m of a surface (clearance_passes.csv says where, and what the plan and map were)";
    EXPECT_GE(reached, 1u) << "the vehicle never reached a goal";
  }

  // ---- latency stability: the first whole minute after warm-up vs the last ----------------------
  const int first = std::min(n_min - 1, static_cast<int>(std::ceil(warmup_s / bucket_s)));
  const int last = n_min - 1;
  const std::vector<std::pair<std::string, Latency Minute::*>> latencies = {
      {"image_to_odom_ms", &Minute::odom}, {"image_to_delta_ms", &Minute::delta}, {"image_to_plan_ms", &Minute::plan}};
  std::printf("latency (median/p95 ms), minute %d vs minute %d:", first, last);
  for (const auto& [name, field] : latencies) {
    const Latency a = per[first].*field, b = per[last].*field;
    std::printf("  %s %s -> %s", name.c_str(), fmt_latency(a).c_str(), fmt_latency(b).c_str());
    summary["latency"][name] = {{"first_minute", first}, {"first_median_ms", a.median}, {"first_p95_ms", a.p95},
                                {"last_median_ms", b.median}, {"last_p95_ms", b.p95}};
    EXPECT_TRUE(std::isfinite(a.median) && std::isfinite(b.median)) << name << ": no matched samples";
    EXPECT_LE(b.median, kLatencyGrowthFactor * a.median + kLatencySlackMs)
        << name << " median grew from " << a.median << " to " << b.median << " ms";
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
