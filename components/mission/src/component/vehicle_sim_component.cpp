// vehicle_sim: the closed-loop mission over DDS (docs/missions.md). A kinematic multirotor
// (kestrel::mission::Vehicle) steered by the pure-pursuit PathFollower on the planner's
// /planner/path, flying on the ESTIMATED pose (/odom or /slam/pose), publishing the true pose on
// /sim/vehicle_pose for sim_camera (vehicle mode). The same component is the mission monitor: it
// scores the flight against the world's ground truth and writes report.json with the mission
// library's writer (MissionResult::to_json), so a DDS run and `kestrel mission run` are compared
// key for key.
//
// Frames: map (REP-103: x forward at take-off, y left, z up), metres, seconds. Stamps are the
// camera's sim time (ns); wall-clock latencies are measured on arrival in this process.
//
// Pacing:
//   lockstep  the vehicle steps exactly 1/camera_rate per frame, once the planner's answer to
//             that frame is in (status whose source_stamp is the frame stamp and whose
//             map_sequence moved on: the plan includes the frame's map update). The new pose,
//             stamped with the frame stamp, also acknowledges the frame to sim_camera
//             (ack_topic = /sim/vehicle_pose). Identical results whatever the composition.
//   realtime  the vehicle integrates at control_rate_hz on the wall clock and flies on whatever
//             the estimator and planner have; the camera free-runs at its own rate.
// Stale-input watchdog (both modes): no fresh plan/pose -> the follower is cleared and the
// vehicle hovers, it never flies an old path.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <optional>
#include <set>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/mission/mission.h"
#include "kestrel/rt/component.h"
#include "kestrel/rt/convert.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::mission {
namespace {

using PoseMsg = geometry_msgs_msg_dds__PoseStamped_;
using OdomMsg = nav_msgs_msg_dds__Odometry_;
using PathMsg = nav_msgs_msg_dds__Path_;
using StatusMsg = kestrel_msg_dds__PlannerStatus_;
using StatsMsg = kestrel_msg_dds__ComponentStats_;
using TwistMsg = geometry_msgs_msg_dds__TwistStamped_;

double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}

nlohmann::json stat_json(const std::vector<double>& v) {
  return {{"median", percentile(v, 0.5)}, {"p95", percentile(v, 0.95)}, {"samples", v.size()}};
}

class VehicleSimComponent : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    const Parameters& p = node.params();
    if (!p.has("mission")) p.fail("mission", "missing: the mission YAML (config/missions/*.yaml)");
    spec_ = MissionSpec::load(p.get_string("mission", ""));
    world_ = std::make_shared<const sim::World>(sim::World::load(spec_.world));
    realtime_ = p.get_choice("mode", "lockstep", {"lockstep", "realtime"}) == "realtime";
    const std::string pose_topic = p.get_string("pose_topic", "/odom");
    const std::string pose_type = p.get_choice("pose_type", "odometry", {"odometry", "pose_stamped"});
    plan_timeout_s_ = p.get_double("plan_timeout_s", 3.0, 0.05, 600.0);
    stale_after_s_ = p.get_double("stale_after_s", 0.5, 0.01, 60.0);
    control_rate_hz_ = p.get_double("control_rate_hz", 50.0, 1.0, 1000.0);
    start_delay_s_ = p.get_double("start_delay_s", 1.0, 0.0, 60.0);
    first_frame_settle_s_ = p.get_double("first_frame_settle_s", 1.0, 0.0, 60.0);
    out_dir_ = p.get_string("out_dir", "");
    if (!out_dir_.empty()) {
      std::filesystem::create_directories(out_dir_);
      est_writer_ = std::make_unique<TrajectoryWriter>(out_dir_ + "/estimate.tum", TrajectoryFormat::kTum);
      gt_writer_ = std::make_unique<TrajectoryWriter>(out_dir_ + "/groundtruth.tum", TrajectoryFormat::kTum);
    }
    exit_at_end_ = p.get_bool("exit_at_end", true);
    const std::vector<std::string> none;
    wait_for_ = p.get_strings("wait_for_components", none);
    dt_ = 1.0 / spec_.camera_rate_hz;
    vehicle_.emplace(spec_.start, spec_.start_yaw, spec_.limits, spec_.wind_mps);
    follower_ = PathFollower(spec_.follower);
    sequence_.emplace(make_goal_sequence(spec_));
    T_map_est_ = vehicle_->pose();  // odom is aligned with map at take-off
    // The reference plan on the exact world takes seconds: off the strand, or the heartbeat stops.
    reference_length_ =
        std::async(std::launch::async, [spec = spec_, world = world_] { return optimal_path_length(*world, spec); })
            .share();

    pose_pub_ = node.create_publisher<PoseMsg>("/sim/vehicle_pose", rt::Qos::state());
    goal_pub_ = node.create_publisher<PoseMsg>("/goal_pose", rt::Qos::events());
    cmd_pub_ = node.create_publisher<TwistMsg>("/cmd_vel", rt::Qos::state());
    // Path before status: a replan publishes its path first, so the path is in when its status is.
    subs_.push_back(node.create_subscription<PathMsg>(
        "/planner/path", rt::Qos::state(), [this](const rt::MessagePtr<PathMsg>& m) { guarded("path", [&] { on_path(*m); }); }));
    subs_.push_back(node.create_subscription<StatusMsg>(
        "/planner/status", rt::Qos::state(),
        [this](const rt::MessagePtr<StatusMsg>& m) { guarded("planner status", [&] { on_status(*m); }); }));
    if (pose_type == "odometry")
      subs_.push_back(node.create_subscription<OdomMsg>(pose_topic, rt::Qos::state(), [this](const rt::MessagePtr<OdomMsg>& m) {
        guarded("odometry", [&] { on_estimate(rt::to_ns(m->header.stamp), rt::to_isometry(m->pose.pose, "odom.pose.pose")); });
      }));
    else
      subs_.push_back(node.create_subscription<PoseMsg>(pose_topic, rt::Qos::state(), [this](const rt::MessagePtr<PoseMsg>& m) {
        guarded("pose", [&] { on_estimate(rt::to_ns(m->header.stamp), rt::to_isometry(m->pose, "pose.pose")); });
      }));
    subs_.push_back(node.create_subscription<OdomMsg>(
        "/sim/ground_truth", rt::Qos::state(),
        [this](const rt::MessagePtr<OdomMsg>& m) { guarded("ground truth", [&] { on_truth(*m); }); }));
    subs_.push_back(node.create_subscription<StatsMsg>(
        "/kestrel/stats", rt::Qos::state(), [this](const rt::MessagePtr<StatsMsg>& m) { on_stats(*m); }));
    node.create_timer(realtime_ ? 1.0 / control_rate_hz_ : 0.02, [this] { guarded("timer", [&] { on_timer(); }); });
    node.set_status("waiting for the pipeline");
    KLOG_INFO(node.name(), "mission " << spec_.name << " (" << (realtime_ ? "realtime" : "lockstep") << "), "
                                      << sequence_->outcomes().size() << " goal(s), flying on " << pose_topic);
  }

  void shutdown() override {
    if (!finished_) finish("stopped before the end of the mission");
  }

 private:
  using WallClock = std::chrono::steady_clock;

  template <class Fn>
  void guarded(const char* what, Fn&& fn) {
    try {
      fn();
    } catch (const std::exception& e) {  // a bad sample is dropped; the watchdog keeps the vehicle safe
      ++rejected_;
      KLOG_WARN(node_->name(), "dropped bad " << what << ": " << e.what());
      node_->set_status(std::string("dropped bad ") + what + ": " + e.what());
    }
  }

  static double wall_s() { return std::chrono::duration<double>(WallClock::now().time_since_epoch()).count(); }

  // --- start-up --------------------------------------------------------------------------------
  // The pipeline is ready when the camera and planner are matched, every listed component has
  // sent a heartbeat, and the planner holds the map and the goal (it then waits for odometry).
  bool pipeline_ready() {
    if (pose_pub_->remote_subscribers() + pose_pub_->local_subscribers() == 0) return false;
    if (goal_pub_->remote_subscribers() + goal_pub_->local_subscribers() == 0) return false;
    for (const auto& c : wait_for_)
      if (!seen_components_.count(c)) return false;
    if (!goal_sent_) {
      publish_goal();
      return false;
    }
    return planner_waiting_for_odometry_;
  }

  // Goals are events (volatile): a planner restarted by the supervisor never saw the current one
  // and would sit at "no goal" while the vehicle hovers. A new match on /goal_pose (the old
  // reader may still be matched until its lease ends) gets the current target again.
  void resend_goal_to_new_subscribers() {
    const uint32_t n = goal_pub_->remote_subscribers() + goal_pub_->local_subscribers();
    const bool new_subscriber = n > goal_subscribers_;
    goal_subscribers_ = n;
    if (!new_subscriber || !goal_sent_) return;
    KLOG_INFO(node_->name(), "new subscriber on /goal_pose (" << n << " matched): goal sent again");
    publish_goal();
  }

  void publish_goal() {
    auto g = rt::make_message<PoseMsg>();
    rt::fill_header(g->header, 0, "map");
    rt::fill_pose(g->pose, Eigen::Isometry3d(Eigen::Translation3d(sequence_->target())));
    goal_pub_->publish(g);
    goal_sent_ = true;
    KLOG_INFO(node_->name(), "goal " << sequence_->index() + 1 << "/" << sequence_->outcomes().size() << ": "
                                     << sequence_->target().transpose());
  }

  void publish_pose(int64_t stamp_ns) {
    auto m = rt::make_message<PoseMsg>();
    rt::fill_header(m->header, stamp_ns, "map");
    rt::fill_pose(m->pose, vehicle_->pose());
    pose_pub_->publish(m);
  }

  // --- inputs ----------------------------------------------------------------------------------
  void on_path(const PathMsg& m) {
    path_stamp_ns_ = rt::to_ns(m.header.stamp);
    path_ = rt::path_points(m, "planner/path");
  }

  void on_status(const StatusMsg& s) {
    const int64_t source = rt::to_ns(s.source_stamp);
    if (!started_) {
      planner_waiting_for_odometry_ = s.status == kestrel_msg_PlannerStatus_Constants_INPUTS_STALE &&
                                      rt::get_string(s.detail).rfind("no odometry", 0) == 0;
      last_map_sequence_ = s.map_sequence;  // frame 0's answer must include frame 0's map update
      return;
    }
    // First answer per source image: the end-to-end latency image -> path.
    if (source > last_latency_source_) {
      auto it = frame_wall_.find(source);
      if (it != frame_wall_.end()) latency_ms_.push_back(1e3 * (wall_s() - it->second));
      last_latency_source_ = source;
    }
    const bool flyable = !path_.empty() && path_stamp_ns_ == source &&
                         (s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID ||
                          s.status == kestrel_msg_PlannerStatus_Constants_START_IN_OBSTACLE ||
                          s.status == kestrel_msg_PlannerStatus_Constants_GOAL_IN_OBSTACLE);
    if (s.map_sequence != last_map_sequence_ || source != last_plan_source_) ++replans_;
    last_plan_source_ = source;
    if (realtime_) {
      plan_flyable_ = flyable;
      plan_wall_ = wall_s();
      if (flyable) set_path();
      return;
    }
    if (!awaiting_ || source != frame_stamp_ns_ || s.map_sequence == last_map_sequence_) return;
    last_map_sequence_ = s.map_sequence;
    if (stale_run_ > 0) {
      KLOG_INFO(node_->name(), "plan back after " << stale_run_ << " stale steps (" << wall_s() - stale_since_
                                                  << " s hovering): " << rt::get_string(s.detail));
      stale_run_ = 0;
    }
    if (flyable) set_path();
    else follower_.clear();
    step_lockstep(false);
  }

  void set_path() {
    std::vector<Eigen::Vector3d> path{T_map_est_.translation()};
    path.insert(path.end(), path_.begin(), path_.end());
    follower_.set_path(path);
    last_path_ = path_;
  }

  void on_estimate(int64_t stamp_ns, const Eigen::Isometry3d& T_odom_base) {
    T_map_est_ = T_odom_base;  // map == odom: no SLAM correction on this topic
    est_stamp_ns_ = stamp_ns;
    est_wall_ = wall_s();
    if (started_) {
      const auto truth = truth_by_stamp_.find(stamp_ns);
      if (truth == truth_by_stamp_.end()) {
        est_by_stamp_[stamp_ns] = T_odom_base.translation();  // the truth of this frame is still on its way
        prune(est_by_stamp_);
      } else {
        score_estimate(stamp_ns, T_odom_base.translation(), truth->second);
        truth_by_stamp_.erase(truth);
      }
    }
    auto w = frame_wall_.find(stamp_ns);
    if (w != frame_wall_.end()) odom_latency_ms_.push_back(1e3 * (wall_s() - w->second));
  }

  void on_truth(const OdomMsg& m) {
    const int64_t stamp = rt::to_ns(m.header.stamp);
    const Eigen::Vector3d p = rt::to_isometry(m.pose.pose, "sim/ground_truth.pose.pose").translation();
    if (!started_) return;
    if (first_stamp_ns_ < 0) first_stamp_ns_ = stamp;
    frame_wall_[stamp] = wall_s();
    while (frame_wall_.size() > 512) frame_wall_.erase(frame_wall_.begin());
    const auto estimate = est_by_stamp_.find(stamp);
    if (estimate == est_by_stamp_.end()) {
      truth_by_stamp_[stamp] = p;
      prune(truth_by_stamp_);
    } else {
      score_estimate(stamp, estimate->second, p);
      est_by_stamp_.erase(estimate);
    }
    ++frames_;
    if (realtime_) return;
    if (awaiting_) {
      KLOG_WARN(node_->name(), "frame " << stamp << " arrived before the plan of " << frame_stamp_ns_);
    }
    if (last_frame_stamp_ns_ >= 0 && std::abs(static_cast<double>(stamp - last_frame_stamp_ns_) * 1e-9 - dt_) > 1e-6)
      node_->set_status("camera period differs from the mission's 1/camera.rate_hz");
    last_frame_stamp_ns_ = stamp;
    frame_stamp_ns_ = stamp;
    awaiting_ = true;
    frame_deadline_ = wall_s() + plan_timeout_s_;
  }

  void on_stats(const StatsMsg& m) {
    const std::string name = rt::get_string(m.component);
    seen_components_.insert(name);
    auto& stages = stage_stats_[name];
    for (uint32_t i = 0; i < m.timings._length; ++i) {
      const auto& t = m.timings._buffer[i];
      stages[rt::get_string(t.name)] = {{"median", t.median_ms}, {"p95", t.p95_ms}, {"count", t.count}};
    }
  }

  // --- stepping ---------------------------------------------------------------------------------
  void on_timer() {
    if (finished_) return;
    const double now = wall_s();
    resend_goal_to_new_subscribers();
    if (!started_) {
      if (!ready_since_) {
        if (pipeline_ready()) ready_since_ = now;
        return;
      }
      if (now - *ready_since_ < start_delay_s_) return;
      started_ = true;
      node_->set_status("flying");
      KLOG_INFO(node_->name(), "pipeline ready: take-off");
      publish_pose(0);  // renders frame 0 (not an ack: no frame is out yet)
      return;
    }
    if (!realtime_) {
      if (held_pose_stamp_ns_ >= 0 && now >= held_until_) {
        publish_pose(held_pose_stamp_ns_);
        held_pose_stamp_ns_ = -1;
      }
      if (awaiting_ && now > frame_deadline_) {
        ++stale_steps_;
        if (stale_run_++ == 0) stale_since_ = frame_deadline_ - plan_timeout_s_;
        KLOG_WARN(node_->name(), "no plan for frame " << frame_stamp_ns_ << " within " << plan_timeout_s_
                                                      << " s: hovering (" << stale_steps_ << " stale steps)");
        follower_.clear();
        step_lockstep(true);
      }
      return;
    }
    // Real time: the watchdog clears the path when plan or pose are stale.
    const bool fresh = plan_flyable_ && now - plan_wall_ < stale_after_s_ && now - est_wall_ < stale_after_s_;
    if (!fresh) {
      if (follower_.has_path()) ++stale_steps_;
      follower_.clear();
    }
    // Wall time actually elapsed: the runtime coalesces ticks a busy strand missed, so a fixed
    // 1/rate step would let the simulated vehicle fall behind the real-time camera.
    const double dt = last_tick_wall_ > 0 ? std::clamp(now - last_tick_wall_, 0.0, 0.2) : 1.0 / control_rate_hz_;
    last_tick_wall_ = now;
    sim_time_ += dt;
    control(dt);
    score(vehicle_->position(), sim_time_);
    if (!finished_) publish_pose(std::llround(sim_time_ * 1e9));
  }

  void control(double dt) {
    const VehicleCommand cmd = follower_.command(T_map_est_.translation(), yaw_of(T_map_est_));
    auto c = rt::make_message<TwistMsg>();
    rt::fill_header(c->header, node_->clock().now_ns(), "map");
    c->twist.linear.x = cmd.velocity_map.x();
    c->twist.linear.y = cmd.velocity_map.y();
    c->twist.linear.z = cmd.velocity_map.z();
    c->twist.angular.z = cmd.yaw_rate;
    cmd_pub_->publish(c);
    vehicle_->step(cmd, dt);
  }

  void step_lockstep(bool stale) {
    awaiting_ = false;
    const double t = static_cast<double>(frame_stamp_ns_ - first_stamp_ns_) * 1e-9;
    // Score the pose the frame was rendered at, then fly one camera period.
    score(vehicle_->position(), t);
    if (finished_) return;
    if (stale) follower_.clear();
    control(dt_);
    if (++steps_ == 1) {
      // The planner turns "inputs fresh" on its own wall-clock timer once odometry flows: let that
      // replan happen before frame 1 in every composition (it does not change the search).
      held_pose_stamp_ns_ = frame_stamp_ns_;
      held_until_ = wall_s() + first_frame_settle_s_;
      return;
    }
    publish_pose(frame_stamp_ns_);  // the next frame's pose and this frame's acknowledgement
  }

  // Frames whose estimate or truth never arrives must not accumulate over a long flight.
  static void prune(std::map<int64_t, Eigen::Vector3d>& unmatched) {
    while (unmatched.size() > 512) unmatched.erase(unmatched.begin());
  }

  // The estimate of one frame against its ground truth: ATE sums, and both positions streamed to
  // estimate.tum / groundtruth.tum so a long (soak) flight is not held in memory.
  void score_estimate(int64_t stamp_ns, const Eigen::Vector3d& estimate, const Eigen::Vector3d& truth) {
    ate_sq_sum_ += (truth - estimate).squaredNorm();
    ++ate_samples_;
    if (!est_writer_) return;
    StampedPose a, b;
    a.t = b.t = static_cast<double>(stamp_ns - first_stamp_ns_) * 1e-9;
    a.T_world_body.translation() = estimate;
    b.T_world_body.translation() = truth;
    est_writer_->append(a);
    gt_writer_->append(b);
  }

  // Ground-truth scoring of the true position p at mission time t (s).
  void score(const Eigen::Vector3d& p, double t) {
    if (last_true_position_) path_length_ += (p - *last_true_position_).norm();
    last_true_position_ = p;
    double clearance = 1e9;
    for (const auto& prim : world_->primitives_at(t)) clearance = std::min(clearance, sim::signed_distance(prim, p));
    min_clearance_ = std::min(min_clearance_, clearance);
    const double above_ground = p.z() - world_->ground_height();
    min_ground_clearance_ = std::min(min_ground_clearance_, above_ground);
    const bool colliding = clearance < spec_.vehicle_radius_m || above_ground < 0.0;
    if (colliding && !in_collision_) ++collisions_;
    in_collision_ = colliding;
    flight_time_ = t;
    // The vehicle moves on to the next target on its own estimate; the goal counts as reached
    // only on the true position (GoalSequence).
    const Eigen::Vector3d estimate = T_map_est_.translation();
    // Decisions on a new estimate only, as in the in-process mission: a stale one says nothing.
    const bool new_estimate = est_stamp_ns_ != sequenced_stamp_ns_;
    sequenced_stamp_ns_ = est_stamp_ns_;
    switch (new_estimate ? sequence_->update(t, estimate) : GoalSequence::Event::kNone) {
      case GoalSequence::Event::kViaReached:
      case GoalSequence::Event::kViaSkipped: publish_goal(); break;
      case GoalSequence::Event::kGoalStalled: finish(""); return;
      case GoalSequence::Event::kNone: break;
    }
    if (sequence_->on_goal_leg() && (p - spec_.goal).norm() < spec_.goal_tolerance_m) {
      sequence_->goal_reached(t, estimate);
      reached_ = true;
      finish("");
      return;
    }
    if (t > spec_.max_time_s) finish("");  // judge(): "goal not reached within max_time_s" (+ skipped via points)
  }

  // --- report ------------------------------------------------------------------------------------
  void finish(const std::string& failure) {
    finished_ = true;
    MissionResult r;
    r.reached_goal = reached_;
    r.collisions = collisions_;
    r.min_clearance_m = min_clearance_;
    r.min_ground_clearance_m = min_ground_clearance_;
    r.path_length_m = path_length_;
    r.ate_rmse_m = ate_samples_ ? std::sqrt(ate_sq_sum_ / static_cast<double>(ate_samples_)) : 0.0;
    r.flight_time_s = flight_time_;
    r.replans = replans_;
    r.last_path = last_path_;
    r.targets = sequence_->outcomes();
    r.stall_reason = sequence_->describe_problem();
    r.failure = failure.empty() ? judge(spec_, r, vehicle_->position()) : failure;
    r.passed = r.failure.empty();
    r.optimal_length_m = reference_length_.get();
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    r.cpu_time_s = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                   1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
    r.peak_rss_mb = static_cast<double>(usage.ru_maxrss) / 1024.0;
    nlohmann::json j = r.to_json(spec_);
    j["mode"] = std::string(realtime_ ? "realtime" : "lockstep") + ", DDS (vehicle_sim)";
    j["frames"] = frames_;
    j["stale_steps"] = stale_steps_;
    j["rejected_inputs"] = rejected_;
    j["latency_ms"] = stat_json(latency_ms_);
    j["latency_image_to_odom_ms"] = stat_json(odom_latency_ms_);
    j["stage_ms"] = stage_stats_;  // per component, from their /kestrel/stats (process-side timings)
    j["final_position"] = {vehicle_->position().x(), vehicle_->position().y(), vehicle_->position().z()};
    KLOG_INFO(node_->name(), "mission " << spec_.name << (r.passed ? " PASSED" : " FAILED: " + r.failure)
                                        << ": reached " << r.reached_goal << ", collisions " << r.collisions
                                        << ", min clearance " << r.min_clearance_m << " m, path " << r.path_length_m
                                        << " m, ATE " << r.ate_rmse_m << " m, frames " << frames_
                                        << ", latency median " << percentile(latency_ms_, 0.5) << " ms");
    node_->set_status(r.passed ? "mission passed" : "mission failed: " + r.failure);
    if (!out_dir_.empty()) {
      std::ofstream(out_dir_ + "/report.json") << j.dump(2) << "\n";
      est_writer_.reset();
      gt_writer_.reset();
    }
    if (exit_at_end_) node_->request_shutdown(r.passed ? 0 : 4);
  }

  rt::Node* node_ = nullptr;
  MissionSpec spec_;
  std::shared_ptr<const sim::World> world_;
  bool realtime_ = false, exit_at_end_ = true;
  double plan_timeout_s_ = 3.0, stale_after_s_ = 0.5, control_rate_hz_ = 50.0, start_delay_s_ = 1.0, dt_ = 0.1;
  std::string out_dir_;
  std::vector<std::string> wait_for_;
  std::shared_ptr<rt::Publisher<PoseMsg>> pose_pub_, goal_pub_;
  std::shared_ptr<rt::Publisher<TwistMsg>> cmd_pub_;
  std::vector<std::shared_ptr<void>> subs_;

  std::optional<Vehicle> vehicle_;
  PathFollower follower_;
  std::optional<GoalSequence> sequence_;  // via points, then the goal
  bool goal_sent_ = false, planner_waiting_for_odometry_ = false, started_ = false, finished_ = false;
  uint32_t goal_subscribers_ = 0;  // matched /goal_pose readers at the last tick
  std::optional<double> ready_since_;
  std::set<std::string> seen_components_;

  Eigen::Isometry3d T_map_est_ = Eigen::Isometry3d::Identity();
  int64_t est_stamp_ns_ = -1;
  int64_t sequenced_stamp_ns_ = -1;  // the estimate the goal sequence last decided on
  double est_wall_ = 0;
  std::vector<Eigen::Vector3d> path_, last_path_;
  int64_t path_stamp_ns_ = -1;
  bool plan_flyable_ = false;
  double plan_wall_ = 0;
  uint64_t last_map_sequence_ = ~0ull;
  int64_t last_plan_source_ = -1, last_latency_source_ = -1;

  bool awaiting_ = false;
  uint64_t steps_ = 0;
  int64_t held_pose_stamp_ns_ = -1;
  double held_until_ = 0, first_frame_settle_s_ = 1.0;
  int64_t frame_stamp_ns_ = -1, last_frame_stamp_ns_ = -1, first_stamp_ns_ = -1;
  double frame_deadline_ = 0, sim_time_ = 0, last_tick_wall_ = 0;
  std::map<int64_t, double> frame_wall_;
  std::map<int64_t, Eigen::Vector3d> truth_by_stamp_;  // truths waiting for their frame's estimate

  // Score.
  bool reached_ = false, in_collision_ = false;
  int collisions_ = 0, replans_ = 0, stale_steps_ = 0, rejected_ = 0, stale_run_ = 0;
  double stale_since_ = 0;
  uint64_t frames_ = 0;
  double min_clearance_ = 1e9, min_ground_clearance_ = 1e9, path_length_ = 0, flight_time_ = 0;
  std::optional<Eigen::Vector3d> last_true_position_;
  std::map<int64_t, Eigen::Vector3d> est_by_stamp_;  // estimates waiting for their frame's truth
  double ate_sq_sum_ = 0;
  size_t ate_samples_ = 0;
  std::unique_ptr<TrajectoryWriter> est_writer_, gt_writer_;
  std::vector<double> latency_ms_, odom_latency_ms_;
  std::shared_future<double> reference_length_;
  std::map<std::string, nlohmann::json> stage_stats_;
};

}  // namespace
}  // namespace kestrel::mission

KESTREL_REGISTER_COMPONENT(kestrel::mission::VehicleSimComponent, "vehicle_sim",
                           "simulated multirotor + path follower on the estimated pose, mission scoring and report");
