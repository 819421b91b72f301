#include "ground_live.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <thread>

#include <octomap/OcTree.h>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/message.h"
#include "kestrel/rt/msgs.h"
#include "kestrel/rt/node.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/strand.h"
#include "kestrel/rt/subscription.h"
#include "map_messages.h"

namespace kestrel::ground {
namespace {

double stamp_s(const builtin_interfaces_msg_dds__Time_& t) { return t.sec + t.nanosec * 1e-9; }

std::vector<Vec3> path_points(const nav_msgs_msg_dds__Path_& p) {
  std::vector<Vec3> out;
  out.reserve(p.poses._length);
  for (uint32_t i = 0; i < p.poses._length; ++i) {
    const auto& q = p.poses._buffer[i].pose.position;
    out.push_back({q.x, q.y, q.z});
  }
  return out;
}

const char* planner_state(uint8_t s) {
  static const char* kNames[] = {"no_goal",          "planning",          "path_valid",    "goal_unreachable",
                                 "goal_in_obstacle", "start_in_obstacle", "inputs_stale",  "goal_reached"};
  return s < 8 ? kNames[s] : "unknown";
}

/// All DDS state lives on one strand; the server is thread-safe.
class LiveBinding {
 public:
  LiveBinding(rt::Context& context, GroundServer& server)
      : server_(server),
        strand_("ground", context.participant()),
        goal_pub_(context, rt::dds_topic_name("/goal_pose"), rt::Qos::events()),
        snapshot_(context, rt::dds_topic_name("/map/snapshot"), rt::Qos::map(), &strand_,
                  [this](const rt::MessagePtr<octomap_mapper::SnapshotMsg>& m) { on_snapshot(*m); }),
        delta_(context, rt::dds_topic_name("/map/delta"), rt::Qos::log(), &strand_,
               [this](const rt::MessagePtr<octomap_mapper::DeltaMsg>& m) { on_delta(*m); }),
        odom_(context, rt::dds_topic_name("/odom"), rt::Qos::state(), &strand_,
              [this](const rt::MessagePtr<nav_msgs_msg_dds__Odometry_>& m) { on_odom(*m); }),
        path_(context, rt::dds_topic_name("/planner/path"), rt::Qos::state(), &strand_,
              [this](const rt::MessagePtr<nav_msgs_msg_dds__Path_>& m) {
                smoothed_ = path_points(*m);
                server_.publish_path(raw_, smoothed_);
              }),
        path_raw_(context, rt::dds_topic_name("/planner/path_raw"), rt::Qos::state(), &strand_,
                  [this](const rt::MessagePtr<nav_msgs_msg_dds__Path_>& m) {
                    raw_ = path_points(*m);
                    server_.publish_path(raw_, smoothed_);
                  }),
        status_(context, rt::dds_topic_name("/planner/status"), rt::Qos::state(), &strand_,
                [this](const rt::MessagePtr<kestrel_msg_dds__PlannerStatus_>& m) { on_status(*m); }),
        stats_(context, rt::dds_topic_name("/kestrel/stats"), rt::Qos::state(), &strand_,
               [this](const rt::MessagePtr<kestrel_msg_dds__ComponentStats_>& m) { on_stats(*m); }) {
    server_.set_goal_callback([this](double x, double y, double z) { publish_goal(x, y, z); });
  }
  ~LiveBinding() {
    server_.set_goal_callback(nullptr);
    strand_.stop();
  }
  /// Called periodically (from the main thread): pushes the map if it changed.
  void tick() {
    strand_.post([this] { push_map(); });
  }

 private:
  void on_snapshot(const octomap_mapper::SnapshotMsg& m) {
    on_map_message(m, "/map/snapshot", [&] { replica_.on_snapshot(m); });
  }
  void on_delta(const octomap_mapper::DeltaMsg& m) {
    // A new session announces itself by a delta; the replica then waits for its snapshot.
    on_map_message(m, "/map/delta", [&] { replica_.on_delta(m); });
  }
  template <class Msg, class Apply>
  void on_map_message(const Msg& m, const char* topic, Apply&& apply) {
    try {
      if (session_ != 0 && m.session != session_) restart("new map session " + std::to_string(m.session));
      session_ = m.session;
      apply();
      map_dirty_ = true;
    } catch (const InputError& e) {
      KLOG_WARN("ground", "dropped " << topic << ": " << e.what());
    }
  }
  void restart(const std::string& why) {
    KLOG_INFO("ground", "vehicle side restarted (" << why << "): resetting");
    replica_ = octomap_mapper::TopicMapReplica();
    raw_.clear();
    smoothed_.clear();
    last_odom_t_ = -1;
    server_.reset();
  }
  void push_map() {
    if (!map_dirty_ || !replica_.synced() || !replica_.tree()) return;
    map_dirty_ = false;
    const octomap::OcTree& tree = *replica_.tree();
    std::vector<std::array<float, 3>> centres;
    for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
      if (!tree.isNodeOccupied(*it)) continue;
      // A pruned leaf stands for its whole cube: expand it into voxels of the finest size.
      const double size = it.getSize(), res = tree.getResolution();
      const int n = std::max(1, static_cast<int>(std::lround(size / res)));
      const double x0 = it.getX() - size / 2 + res / 2, y0 = it.getY() - size / 2 + res / 2,
                   z0 = it.getZ() - size / 2 + res / 2;
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
          for (int k = 0; k < n; ++k)
            centres.push_back({static_cast<float>(x0 + i * res), static_cast<float>(y0 + j * res),
                               static_cast<float>(z0 + k * res)});
    }
    server_.publish_voxels(centres, tree.getResolution());
  }
  void on_odom(const nav_msgs_msg_dds__Odometry_& m) {
    const double t = stamp_s(m.header.stamp);
    if (last_odom_t_ >= 0 && t + 1.0 < last_odom_t_) restart("odometry time went back");
    last_odom_t_ = t;
    const auto& p = m.pose.pose;
    if (!std::isfinite(p.position.x) || !std::isfinite(p.position.y) || !std::isfinite(p.position.z)) return;
    Pose pose;
    pose.t = t;
    pose.position = {p.position.x, p.position.y, p.position.z};
    pose.orientation = {p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w};
    server_.publish_pose(pose);
  }
  void on_status(const kestrel_msg_dds__PlannerStatus_& m) {
    server_.publish_planner_status({{"state", planner_state(m.status)},
                                    {"detail", m.detail ? m.detail : ""},
                                    {"path_length_m", m.length_m},
                                    {"cost", m.cost},
                                    {"replans", m.replans},
                                    {"plan_ms", m.plan_ms},
                                    {"map_sequence", m.map_sequence},
                                    // The goal the planner is working on (after any snap to free
                                    // space): lets the page confirm a clicked goal arrived.
                                    {"goal", nlohmann::json::array({m.goal.x, m.goal.y, m.goal.z})}});
  }
  void on_stats(const kestrel_msg_dds__ComponentStats_& m) {
    const std::string name = m.component ? m.component : "?";
    double latency = 0;
    std::string detail;
    for (uint32_t i = 0; i < m.timings._length; ++i) {
      const auto& s = m.timings._buffer[i];
      latency = std::max(latency, s.median_ms);
      if (!detail.empty()) detail += ", ";
      detail += std::string(s.name ? s.name : "?") + " " + std::to_string(s.median_ms).substr(0, 5) + " ms";
    }
    stats_table_[name] = {{"name", name},
                          {"rate_hz", nullptr},
                          {"latency_ms", latency},
                          {"status", m.status ? m.status : ""},
                          {"detail", detail},
                          {"cpu_percent", m.cpu_percent},
                          {"rss_mb", static_cast<double>(m.rss_bytes) / 1e6}};
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& [n, row] : stats_table_) rows.push_back(row);
    server_.publish_stats(rows);
  }
  void publish_goal(double x, double y, double z) {
    auto g = rt::make_message<geometry_msgs_msg_dds__PoseStamped_>();
    const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                        std::chrono::system_clock::now().time_since_epoch())
                        .count();
    g->header.stamp.sec = static_cast<int32_t>(ns / 1000000000);
    g->header.stamp.nanosec = static_cast<uint32_t>(ns % 1000000000);
    rt::set_string(g->header.frame_id, "map");
    g->pose.position.x = x;
    g->pose.position.y = y;
    g->pose.position.z = z;
    g->pose.orientation.w = 1.0;
    goal_pub_.publish(g);
    std::printf("goal published on /goal_pose: x=%.3f y=%.3f z=%.3f\n", x, y, z);
    std::fflush(stdout);
  }

  GroundServer& server_;
  rt::Strand strand_;
  rt::Publisher<geometry_msgs_msg_dds__PoseStamped_> goal_pub_;
  // Strand-only state.
  octomap_mapper::TopicMapReplica replica_;
  uint64_t session_ = 0;
  bool map_dirty_ = false;
  double last_odom_t_ = -1;
  std::vector<Vec3> raw_, smoothed_;
  std::map<std::string, nlohmann::json> stats_table_;
  rt::Subscription<octomap_mapper::SnapshotMsg> snapshot_;
  rt::Subscription<octomap_mapper::DeltaMsg> delta_;
  rt::Subscription<nav_msgs_msg_dds__Odometry_> odom_;
  rt::Subscription<nav_msgs_msg_dds__Path_> path_, path_raw_;
  rt::Subscription<kestrel_msg_dds__PlannerStatus_> status_;
  rt::Subscription<kestrel_msg_dds__ComponentStats_> stats_;
};

}  // namespace

void run_live(GroundServer& server, const std::atomic<int>& stop, double duration_s, int domain_id) {
  rt::ContextOptions co;
  co.domain_id = domain_id;
  co.process_name = "kestrel-ground";
  rt::Context context(co);
  LiveBinding binding(context, server);
  const auto t0 = std::chrono::steady_clock::now();
  while (stop == 0) {
    if (duration_s > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >= duration_s)
      break;
    binding.tick();  // map pushes at most 5 Hz: a replica walk per delta would be wasteful
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
}

}  // namespace kestrel::ground
