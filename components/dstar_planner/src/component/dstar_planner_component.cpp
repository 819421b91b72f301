// dstar_planner: the DDS adapter of the D* Lite planner (docs/planning.md "DDS component").
//
// Inputs: /map/snapshot + /map/delta (a MapReplica of the mapper's tree, deltas applied in
// sequence; a gap or a new session -> INPUTS_STALE until the next snapshot), /odom (start; map ==
// odom unless /tf carries map->odom), /goal_pose. Outputs: /planner/path (smoothed),
// /planner/path_raw (grid path), /planner/status. Never a silent old path: every status that is
// not a flyable plan goes out with an EMPTY path.
//
// Time order (docs/planning.md "Old and duplicate inputs"): odometry and goals carry header stamps,
// deltas a sequence number. A sample that is not newer than the last one taken (stamp 0 = unstamped,
// always taken) is ignored and counted in the status detail, so a late or replayed pose cannot move
// the start backwards and a late goal cannot replace the operator's newer one.
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/dstar_planner/octree_changes.h"
#include "kestrel/dstar_planner/planner.h"
#include "kestrel/octomap_mapper/octree_delta.h"
#include "map_messages.h"  // kestrel_octomap_mapper_msgs: topic <-> library types
#include "kestrel/rt/component.h"
#include "kestrel/rt/convert.h"

namespace kestrel::planning {
namespace {

using octomap_mapper::DeltaMsg;
using octomap_mapper::SnapshotMsg;
using octomap_mapper::delta_from_msg;
using octomap_mapper::snapshot_from_msg;
using OdomMsg = nav_msgs_msg_dds__Odometry_;
using GoalMsg = geometry_msgs_msg_dds__PoseStamped_;
using TfMsg = tf2_msgs_msg_dds__TFMessage_;
using PathMsg = nav_msgs_msg_dds__Path_;
using StatusMsg = kestrel_msg_dds__PlannerStatus_;

// Map-resolution cell changes of an octree delta (pruned nodes expanded, octree_changes.h).
std::vector<CellChange> changes_from_delta(const octomap_mapper::OctreeDelta& delta) {
  std::vector<CellChange> out;
  for (const auto& r : delta.records) append_node_changes(r.key[0], r.key[1], r.key[2], r.depth, r.log_odds, &out);
  return out;
}

uint8_t status_code(PlanStatus s) {
  switch (s) {
    case PlanStatus::kPathValid: return kestrel_msg_PlannerStatus_Constants_PATH_VALID;
    case PlanStatus::kGoalUnreachable: return kestrel_msg_PlannerStatus_Constants_GOAL_UNREACHABLE;
    case PlanStatus::kGoalInObstacle: return kestrel_msg_PlannerStatus_Constants_GOAL_IN_OBSTACLE;
    case PlanStatus::kStartInObstacle: return kestrel_msg_PlannerStatus_Constants_START_IN_OBSTACLE;
    case PlanStatus::kNoGoal: return kestrel_msg_PlannerStatus_Constants_NO_GOAL;
    case PlanStatus::kNoStart: return kestrel_msg_PlannerStatus_Constants_INPUTS_STALE;
    case PlanStatus::kExpansionLimit: return kestrel_msg_PlannerStatus_Constants_GOAL_UNREACHABLE;
  }
  return kestrel_msg_PlannerStatus_Constants_GOAL_UNREACHABLE;
}

std::string fmt(const Eigen::Vector3d& v) {
  std::ostringstream os;
  os << '(' << v.x() << ", " << v.y() << ", " << v.z() << ')';
  return os.str();
}

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// Samples dropped because of their stamp or sequence; reported in every status detail once
// non-zero (a permanent record: these mean a misbehaving publisher or network).
struct IgnoredInputs {
  uint64_t odometry = 0;  // stamp not newer than the last pose taken
  uint64_t goals = 0;     // stamp not newer than the newest stamped goal (late or second delivery)
  uint64_t deltas = 0;    // a sequence number already applied or buffered
  std::string summary() const {
    std::string s;
    auto add = [&](uint64_t n, const char* what) {
      if (n == 0) return;
      s += (s.empty() ? "ignored: " : ", ") + std::to_string(n) + " " + what;
    };
    add(odometry, "odometry (stamp not newer)");
    add(goals, "goal (stamp not newer)");
    add(deltas, "delta (duplicate sequence)");
    return s;
  }
};

class DStarPlannerComponent : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    const Parameters& p = node.params();
    options_.grid.resolution = p.get_double("resolution", 0.2, 0.01, 10.0);
    options_.grid.safety_radius = p.get_double("safety_radius", 1.4, 0.0, 20.0);
    options_.grid.occupied_threshold = p.get_double("occupied_threshold", 0.5, 0.0, 0.999);
    options_.grid.obstacle_hold_s = p.get_double("obstacle_hold_s", options_.grid.obstacle_hold_s, 0.0, 60.0);
    options_.grid.unknown_cost = p.get_choice("unknown", "free", {"free", "occupied"}) == "free" ? 0.0 : 1.0;
    options_.grid.grow_margin_cells = static_cast<int>(p.get_int("grow_margin_cells", 8, 0, 1000));
    options_.search.cost_scale = p.get_double("cost_scale", -1.0, -1.0, 1000.0);
    options_.search.allow_corner_cutting = p.get_bool("corner_cutting", false);
    options_.search.max_expansions = static_cast<size_t>(p.get_int("max_expansions", 20'000'000, 1000));
    options_.smoothing.prune = p.get_bool("prune", true);
    options_.smoothing.spline = p.get_bool("spline", true);
    options_.smoothing.sample_spacing = p.get_double("sample_spacing", 0.1, 0.005, 10.0);
    options_.queue = p.get_choice("queue", "binary", {"binary", "lazy"}) == "lazy" ? QueueKind::kLazyHeap
                                                                                   : QueueKind::kBinaryHeap;
    options_.snap_radius = p.get_double("snap_radius", 2.0, 0.0, 50.0);
    options_.domain_margin = p.get_double("domain_margin", 2.0, 0.0, 100.0);
    stale_after_s_ = p.get_double("stale_after_s", 1.0, 0.05, 3600.0);
    replan_period_s_ = p.get_double("replan_period_s", 1.0, 0.0, 3600.0);
    goal_tolerance_m_ = p.get_double("goal_tolerance_m", 0.5, 0.0, 100.0);
    max_goal_outside_m_ = p.get_double("max_goal_outside_m", 50.0, 0.0, 1e5);

    path_pub_ = node.create_publisher<PathMsg>("/planner/path", rt::Qos::state());
    raw_pub_ = node.create_publisher<PathMsg>("/planner/path_raw", rt::Qos::state());
    status_pub_ = node.create_publisher<StatusMsg>("/planner/status", rt::Qos::state());
    subs_.push_back(node.create_subscription<SnapshotMsg>(
        "/map/snapshot", rt::Qos::map(), [this](const rt::MessagePtr<SnapshotMsg>& m) { guarded("map/snapshot", [&] { on_snapshot(*m); }); }));
    subs_.push_back(node.create_subscription<DeltaMsg>(
        "/map/delta", rt::Qos::log(), [this](const rt::MessagePtr<DeltaMsg>& m) { guarded("map/delta", [&] { on_delta(*m); }); }));
    subs_.push_back(node.create_subscription<OdomMsg>(
        "/odom", rt::Qos::state(), [this](const rt::MessagePtr<OdomMsg>& m) { guarded("odom", [&] { on_odom(*m); }); }));
    subs_.push_back(node.create_subscription<GoalMsg>(
        "/goal_pose", rt::Qos::events(), [this](const rt::MessagePtr<GoalMsg>& m) { guarded("goal_pose", [&] { on_goal(*m); }); }));
    subs_.push_back(node.create_subscription<TfMsg>(
        "/tf", rt::Qos::state(), [this](const rt::MessagePtr<TfMsg>& m) { guarded("tf", [&] { on_tf(*m); }); }));
    // Staleness is checked often (cheap); a full replan runs at most every replan_period_s when
    // no event asked for one.
    node.create_timer(std::min(0.1, stale_after_s_ / 4), [this] { guarded("timer", [&] { on_timer(); }); });
    node.set_status("waiting for snapshot");
  }

 private:
  // Bad input from a topic: log, report, drop the sample; state stays as it was.
  template <class Fn>
  void guarded(const char* what, Fn&& fn) {
    try {
      fn();
    } catch (const std::exception& e) {  // InputError from the decoders; anything else is logged the same way
      KLOG_WARN(node_->name(), "dropped bad " << what << " input: " << e.what());
      if (std::string(what) == "goal_pose") {
        goal_.reset();  // the operator replaced the goal: hover rather than fly to the old one
        rejected_ = std::string("goal rejected: ") + e.what();
      } else {
        rejected_ = std::string(what) + " rejected: " + e.what();
      }
      replan("bad input");
    }
  }

  double now_s() const { return static_cast<double>(rt::Clock::monotonic_ns()) * 1e-9; }

  // --- map ---------------------------------------------------------------------------------
  void on_snapshot(const SnapshotMsg& msg) {
    if (synced() && msg.session == session_) return;  // deltas keep us current; gaps are detected on them
    const octomap_mapper::OctreeSnapshot s = snapshot_from_msg(msg);
    publish_status(kestrel_msg_PlannerStatus_Constants_PLANNING, "loading map snapshot", nullptr);
    rt::ScopedTimer t(node_->timing("load_snapshot"));
    octomap_mapper::MapReplica replica;
    replica.apply(s);
    if (!replica.tree()) throw InputError("map/snapshot", "octomap.data", "no tree");
    PlannerOptions o = options_;
    o.grid.map_resolution = replica.tree()->getResolution();
    if (o.grid.resolution < o.grid.map_resolution) {
      KLOG_WARN(node_->name(), "planning resolution " << o.grid.resolution << " < map resolution "
                                                     << o.grid.map_resolution << ": using the map resolution");
      o.grid.resolution = o.grid.map_resolution;
    }
    auto planner = std::make_unique<Planner>(o);
    planner->load_octree(*replica.tree());
    replica_ = std::move(replica);
    planner_ = std::move(planner);
    session_ = msg.session;
    snapshot_sequence_ = s.sequence;
    waiting_reason_.clear();
    map_stamp_ns_ = rt::to_ns(msg.header.stamp);
    last_start_cell_.reset();
    if (pending_session_ != session_) pending_.clear();
    pending_session_ = session_;
    ++snapshots_;
    KLOG_INFO(node_->name(), "loaded snapshot session " << session_ << " sequence " << s.sequence << " ("
                                                        << planner_->grid().num_cells() << " planning cells)");
    drain();
    replan("snapshot");
  }

  void on_delta(const DeltaMsg& msg) {
    octomap_mapper::OctreeDelta d = delta_from_msg(msg);
    if (msg.session != pending_session_) {  // a new session: deltas of the old one are useless
      pending_.clear();
      pending_session_ = msg.session;
    }
    if (synced() && msg.session != session_) {
      lost_sync("new map session " + std::to_string(msg.session));
    }
    // The sequence number orders deltas; a second delivery of one (a replaying or duplicate
    // writer) is dropped, the first copy stays, whatever the second one says. Deltas the snapshot
    // already covers are expected (transient-local history on joining) and not counted.
    const uint64_t seq = msg.sequence_number;
    const bool applied = planner_ && msg.session == session_ && seq > snapshot_sequence_ && seq <= replica_.sequence();
    if (applied || pending_.count(seq) > 0) {
      ++ignored_.deltas;
      KLOG_WARN(node_->name(), "ignored duplicate delta: session " << msg.session << " sequence " << seq
                                                                  << (applied ? " (already applied)" : " (already buffered)"));
      return;
    }
    // An older stamp on the next sequence is applied: the sequence is the mapper's order, and the
    // grid's obstacle-hold clock never runs backwards (PlanningGrid::apply_changes).
    const int64_t stamp = rt::to_ns(msg.header.stamp);
    pending_.emplace(seq, PendingDelta{std::move(d), stamp});
    while (pending_.size() > 1024) pending_.erase(pending_.begin());
    if (drain() > 0) replan("delta");
  }

  // Applies buffered deltas that directly follow the replica. Returns how many were applied.
  size_t drain() {
    if (!synced() || pending_session_ != session_) return 0;
    size_t applied = 0;
    while (!pending_.empty() && pending_.begin()->first <= replica_.sequence()) pending_.erase(pending_.begin());
    while (!pending_.empty()) {
      auto it = pending_.begin();
      if (it->first != replica_.sequence() + 1) {
        lost_sync("delta gap: have " + std::to_string(replica_.sequence()) + ", next " + std::to_string(it->first));
        break;
      }
      rt::ScopedTimer t(node_->timing("apply_delta"));
      std::vector<CellChange> changes;
      try {
        changes = changes_from_delta(it->second.delta);
      } catch (const InputError& e) {  // the replica cannot follow this delta: resynchronise
        pending_.erase(it);
        lost_sync(std::string("bad delta: ") + e.what());
        break;
      }
      if (!replica_.apply(it->second.delta)) break;
      planner_->apply_changes(changes, static_cast<double>(it->second.stamp_ns) * 1e-9);
      map_stamp_ns_ = std::max(map_stamp_ns_, it->second.stamp_ns);
      pending_.erase(it);
      ++applied;
    }
    return applied;
  }

  void lost_sync(const std::string& why) {
    if (!waiting_reason_.empty()) return;
    waiting_reason_ = why;
    KLOG_WARN(node_->name(), why << ": waiting for a snapshot");
    replan("map lost");
  }

  bool synced() const {
    return planner_ && waiting_reason_.empty() && replica_.state() == octomap_mapper::MapReplica::State::kSynced;
  }

  // --- vehicle and goal -----------------------------------------------------------------------
  void on_tf(const TfMsg& msg) {
    for (uint32_t i = 0; i < msg.transforms._length; ++i) {
      const auto& t = msg.transforms._buffer[i];
      if (rt::get_string(t.header.frame_id) == "map" && rt::get_string(t.child_frame_id) == "odom")
        T_map_odom_ = rt::to_isometry(t.transform, "tf.transforms.transform");
    }
  }

  void on_odom(const OdomMsg& msg) {
    const Eigen::Isometry3d T_odom_base = rt::to_isometry(msg.pose.pose, "odom.pose.pose");
    const int64_t stamp = rt::to_ns(msg.header.stamp);
    const bool was_stale = odom_stale();
    // While odometry flows, a pose not newer than the last one is a late or repeated delivery and
    // would move the start backwards. Once it is stale the source may have restarted with a new
    // clock: the next pose is taken whatever its stamp (the vehicle holds meanwhile).
    if (!was_stale && stamp != 0 && stamp <= odom_stamp_ns_) {
      if (++ignored_.odometry % 100 == 1)
        KLOG_WARN(node_->name(), "ignored odometry stamped " << stamp << " ns, not newer than " << odom_stamp_ns_
                                                             << " ns (" << ignored_.odometry << " so far)");
      return;
    }
    start_ = Eigen::Vector3d((T_map_odom_ * T_odom_base).translation());
    odom_stamp_ns_ = stamp;
    last_odom_s_ = now_s();
    if (was_stale) {
      replan("odometry back");
      return;
    }
    if (!planner_) return;
    const Index3 cell = planner_->grid().cell_of(*start_);
    if (!last_start_cell_ || std::abs(cell.x - last_start_cell_->x) > 1 || std::abs(cell.y - last_start_cell_->y) > 1 ||
        std::abs(cell.z - last_start_cell_->z) > 1)
      replan("start moved");
  }

  void on_goal(const GoalMsg& msg) {
    const std::string frame = rt::get_string(msg.header.frame_id);
    const int64_t stamp = rt::to_ns(msg.header.stamp);
    // The newest stamped goal is the operator's intent, also when it was rejected: an older one
    // arriving late must not replace it. The same stamp again is a second delivery of that goal.
    // Unstamped goals (stamp 0, e.g. a mission's goal sequence) are always taken.
    if (stamp != 0 && stamp <= newest_goal_stamp_ns_) {
      ++ignored_.goals;
      KLOG_WARN(node_->name(), "ignored goal stamped " << stamp << " ns: the newest goal is stamped "
                                                       << newest_goal_stamp_ns_ << " ns");
      replan("goal ignored");  // the operator sees the count and that the current goal stands
      return;
    }
    if (stamp != 0) newest_goal_stamp_ns_ = stamp;
    const Eigen::Isometry3d T = rt::to_isometry(msg.pose, "goal_pose.pose");
    Eigen::Vector3d g = T.translation();
    if (frame == "odom") {
      g = T_map_odom_ * g;
    } else if (!frame.empty() && frame != "map") {
      throw InputError("goal_pose", "header.frame_id", "frame '" + frame + "' is neither map nor odom");
    }
    if (planner_ && replica_.tree()) {
      double x0, y0, z0, x1, y1, z1;
      replica_.tree()->getMetricMin(x0, y0, z0);
      replica_.tree()->getMetricMax(x1, y1, z1);
      const Eigen::Vector3d lo(x0, y0, z0), hi(x1, y1, z1);
      const double outside = (g.cwiseMax(lo).cwiseMin(hi) - g).norm();
      if (replica_.tree()->size() > 0 && outside > max_goal_outside_m_)
        throw InputError("goal_pose", "pose.position",
                         fmt(g) + " is " + fmt(outside) + " m outside the map bounds " + fmt(lo) + " - " + fmt(hi) +
                             " (max_goal_outside_m " + fmt(max_goal_outside_m_) + ")");
    }
    goal_ = g;
    goal_stamp_ns_ = stamp;
    rejected_.clear();
    KLOG_INFO(node_->name(), "new goal " << fmt(g));
    replan("goal");
  }

  bool odom_stale() const { return !start_ || now_s() - last_odom_s_ > stale_after_s_; }

  void on_timer() {
    const bool stale = odom_stale() || !synced();
    if (stale != stale_seen_) {
      stale_seen_ = stale;
      replan(stale ? "inputs stale" : "inputs fresh");
    } else if (replan_period_s_ > 0 && now_s() - last_plan_s_ >= replan_period_s_) {
      replan("period");
    }
  }

  // --- planning --------------------------------------------------------------------------------
  void replan(const char* why) {
    rt::ScopedTimer t(node_->timing("replan"));
    last_plan_s_ = now_s();
    if (!goal_) {
      publish_status(kestrel_msg_PlannerStatus_Constants_NO_GOAL, rejected_.empty() ? "no goal" : rejected_, nullptr);
      return;
    }
    std::string stale;
    if (!planner_) stale = "waiting for snapshot";
    else if (!waiting_reason_.empty()) stale = "waiting for snapshot (" + waiting_reason_ + ")";
    else if (!start_) stale = "no odometry yet";
    else if (odom_stale()) stale = "no odometry for " + std::to_string(now_s() - last_odom_s_) + " s";
    if (!stale.empty()) {
      publish_status(kestrel_msg_PlannerStatus_Constants_INPUTS_STALE, stale, nullptr);
      return;
    }
    if ((*start_ - *goal_).norm() <= goal_tolerance_m_) {
      publish_status(kestrel_msg_PlannerStatus_Constants_GOAL_REACHED, "within goal_tolerance_m", nullptr);
      return;
    }
    PlanResult r;
    try {
      planner_->set_goal(*goal_);  // same goal: keeps the D* Lite search
      planner_->update_start(*start_);
      r = planner_->plan();
    } catch (const InputError& e) {
      KLOG_WARN(node_->name(), "plan failed: " << e.what());
      publish_status(kestrel_msg_PlannerStatus_Constants_GOAL_UNREACHABLE, std::string("plan failed: ") + e.what(),
                     nullptr);
      return;
    }
    last_start_cell_ = planner_->grid().cell_of(*start_);
    ++replans_;
    std::string detail = std::string(to_string(r.status)) + (r.fallback_used ? " (fallback to nearest free cell)" : "") +
                         "; trigger: " + why;
    if (!rejected_.empty()) detail += "; " + rejected_;
    publish_status(status_code(r.status), detail, &r);
  }

  // Publishes path, raw path and status together. `r` == nullptr (or a result without a path):
  // empty paths — a consumer never sees an old path next to a non-flyable status.
  void publish_status(uint8_t code, std::string detail, const PlanResult* r) {
    const std::string ignored = ignored_.summary();
    if (!ignored.empty()) detail += "; " + ignored;
    const bool with_path = r && r->has_path();
    const int64_t source = std::max({map_stamp_ns_, odom_stamp_ns_, goal_stamp_ns_});
    auto path = rt::make_message<PathMsg>();
    auto raw = rt::make_message<PathMsg>();
    rt::fill_path(*path, with_path ? r->smoothed_path : std::vector<Eigen::Vector3d>{}, source, "map");
    rt::fill_path(*raw, with_path ? r->raw_path : std::vector<Eigen::Vector3d>{}, source, "map");
    auto s = rt::make_message<StatusMsg>();
    rt::fill_header(s->header, node_->clock().now_ns(), "map");
    s->status = code;
    rt::set_string(s->detail, detail);
    const Eigen::Vector3d g = r && r->fallback_used ? r->goal_used : goal_.value_or(Eigen::Vector3d::Zero());
    s->goal.x = g.x();
    s->goal.y = g.y();
    s->goal.z = g.z();
    s->cost = with_path ? r->cost : -1.0;
    s->length_m = with_path ? r->length_m : 0.0;
    s->plan_ms = r ? r->ms : 0.0;
    s->expansions = r ? static_cast<uint32_t>(r->expansions) : 0u;
    s->map_sequence = planner_ ? replica_.sequence() : 0;
    s->source_stamp = rt::to_time(source);
    s->replans = replans_;
    path_pub_->publish(path);
    raw_pub_->publish(raw);
    status_pub_->publish(s);
    if (code != last_code_) KLOG_INFO(node_->name(), "status " << int(code) << ": " << detail);
    last_code_ = code;
    node_->set_status(detail);
  }

  struct PendingDelta {
    octomap_mapper::OctreeDelta delta;
    int64_t stamp_ns = 0;
  };

  rt::Node* node_ = nullptr;
  PlannerOptions options_;
  double stale_after_s_ = 1.0, replan_period_s_ = 1.0, goal_tolerance_m_ = 0.5, max_goal_outside_m_ = 50.0;
  std::shared_ptr<rt::Publisher<PathMsg>> path_pub_, raw_pub_;
  std::shared_ptr<rt::Publisher<StatusMsg>> status_pub_;
  std::vector<std::shared_ptr<void>> subs_;

  octomap_mapper::MapReplica replica_;
  std::unique_ptr<Planner> planner_;
  uint64_t session_ = 0, pending_session_ = 0, snapshots_ = 0, replans_ = 0;
  uint64_t snapshot_sequence_ = 0;  // the map state the loaded snapshot covers
  std::map<uint64_t, PendingDelta> pending_;
  std::string waiting_reason_;  // non-empty: the replica lost sync and waits for a snapshot

  Eigen::Isometry3d T_map_odom_ = Eigen::Isometry3d::Identity();
  std::optional<Eigen::Vector3d> start_, goal_;
  std::optional<Index3> last_start_cell_;
  double last_odom_s_ = 0, last_plan_s_ = 0;
  int64_t map_stamp_ns_ = 0, odom_stamp_ns_ = 0, goal_stamp_ns_ = 0;
  int64_t newest_goal_stamp_ns_ = 0;  // of any stamped goal received, taken or rejected
  IgnoredInputs ignored_;
  std::string rejected_;
  bool stale_seen_ = true;
  uint8_t last_code_ = 255;
};

}  // namespace
}  // namespace kestrel::planning

KESTREL_REGISTER_COMPONENT(kestrel::planning::DStarPlannerComponent, "dstar_planner",
                           "3D D* Lite planner on the octree map: /map/* + /odom + /goal_pose -> /planner/*");
