// The dstar_planner component end to end: a real `kestrel launch` process, the test process
// playing mapper (snapshot + delta), odometry and operator (`kestrel goal`).
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <octomap/OcTree.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <thread>

#include "kestrel/octomap_mapper/octree_delta.h"
#include "map_messages.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/node.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

using StatusMsg = kestrel_msg_dds__PlannerStatus_;
using PathMsg = nav_msgs_msg_dds__Path_;
constexpr double kRes = 0.2;
constexpr double kRadius = 1.4;
constexpr uint64_t kSession = 7;

// Occupied voxel centres of the synthetic world, kept for brute-force clearance checks.
struct World {
  octomap::OcTree tree{kRes};
  std::vector<Eigen::Vector3d> occupied;
  std::vector<octomap_mapper::LeafRecord> add_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
    std::vector<octomap_mapper::LeafRecord> records;
    for (double x = lo.x() + kRes / 2; x < hi.x(); x += kRes)
      for (double y = lo.y() + kRes / 2; y < hi.y(); y += kRes)
        for (double z = lo.z() + kRes / 2; z < hi.z(); z += kRes) {
          const octomap::OcTreeKey k = tree.coordToKey(x, y, z);
          tree.setNodeValue(k, 2.0f);
          const octomap::point3d c = tree.keyToCoord(k);
          occupied.emplace_back(c.x(), c.y(), c.z());
          octomap_mapper::LeafRecord r;
          r.key = k;
          r.depth = 16;
          r.log_odds = 2.0f;
          records.push_back(r);
        }
    return records;
  }
  double clearance(const Eigen::Vector3d& p) const {
    double d = 1e9;
    for (const auto& o : occupied) d = std::min(d, (o - p).norm());
    return d;
  }
};

struct Seen {
  uint8_t status = 255;
  std::string detail;
  uint64_t replans = 0, map_sequence = 0;
  int64_t source_ns = 0;
  double plan_ms = 0;
};

class Listener {
 public:
  explicit Listener(rt::Context& context)
      : strand_("listener", context.participant()),
        status_(context, rt::dds_topic_name("/planner/status"), rt::Qos::state(), &strand_,
                [this](const rt::MessagePtr<StatusMsg>& m) {
                  std::lock_guard<std::mutex> l(mutex_);
                  last_.status = m->status;
                  last_.detail = rt::get_string(m->detail);
                  last_.replans = m->replans;
                  last_.map_sequence = m->map_sequence;
                  last_.source_ns = rt::to_ns(m->source_stamp);
                  last_.plan_ms = m->plan_ms;
                  if (first_seen_.emplace(m->map_sequence, std::chrono::steady_clock::now()).second)
                    first_status_[m->map_sequence] = last_;
                  ++count_;
                }),
        path_(context, rt::dds_topic_name("/planner/path"), rt::Qos::state(), &strand_,
              [this](const rt::MessagePtr<PathMsg>& m) {
                std::lock_guard<std::mutex> l(mutex_);
                paths_[rt::to_ns(m->header.stamp)] = rt::path_points(*m, "planner/path");
                last_path_ = paths_[rt::to_ns(m->header.stamp)];
                while (paths_.size() > 64) paths_.erase(paths_.begin());
              }) {}
  Seen last() {
    std::lock_guard<std::mutex> l(mutex_);
    return last_;
  }
  uint64_t count() {
    std::lock_guard<std::mutex> l(mutex_);
    return count_;
  }
  /// The path published with the current status (same source stamp), if it arrived.
  bool path_of_last(std::vector<Eigen::Vector3d>* out) {
    std::lock_guard<std::mutex> l(mutex_);
    auto it = paths_.find(last_.source_ns);
    if (it == paths_.end()) return false;
    *out = it->second;
    return true;
  }
  /// When the first status built on map state `sequence` arrived.
  std::chrono::steady_clock::time_point first_seen(uint64_t sequence) {
    std::lock_guard<std::mutex> l(mutex_);
    return first_seen_.at(sequence);
  }
  Seen first_status(uint64_t sequence) {
    std::lock_guard<std::mutex> l(mutex_);
    return first_status_.at(sequence);
  }
  std::vector<Eigen::Vector3d> last_path() {
    std::lock_guard<std::mutex> l(mutex_);
    return last_path_;
  }

 private:
  rt::Strand strand_;
  std::mutex mutex_;
  Seen last_;
  uint64_t count_ = 0;
  std::map<uint64_t, std::chrono::steady_clock::time_point> first_seen_;
  std::map<uint64_t, Seen> first_status_;
  std::map<int64_t, std::vector<Eigen::Vector3d>> paths_;
  std::vector<Eigen::Vector3d> last_path_;
  rt::Subscription<StatusMsg> status_;
  rt::Subscription<PathMsg> path_;
};

// Publishes /odom at 20 Hz while enabled.
class OdomSource {
 public:
  OdomSource(rt::Context& context, Eigen::Vector3d p)
      : pub_(context, rt::dds_topic_name("/odom"), rt::Qos::state()), position_(p) {
    thread_ = std::thread([this] {
      while (!stop_) {
        if (enabled_) {
          auto m = rt::make_message<nav_msgs_msg_dds__Odometry_>();
          rt::fill_header(m->header, rt::Clock::wall_ns(), "odom");
          rt::set_string(m->child_frame_id, "base_link");
          rt::fill_pose(m->pose.pose, Eigen::Isometry3d(Eigen::Translation3d(position_)));
          pub_.publish(m);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  ~OdomSource() {
    stop_ = true;
    thread_.join();
  }
  void set_enabled(bool e) { enabled_ = e; }

 private:
  rt::Publisher<nav_msgs_msg_dds__Odometry_> pub_;
  Eigen::Vector3d position_;
  std::atomic<bool> enabled_{true}, stop_{false};
  std::thread thread_;
};

void expect_clearance(const World& w, const std::vector<Eigen::Vector3d>& path, double tolerance,
                      const char* what) {
  double worst = 1e9;
  for (const auto& p : path) worst = std::min(worst, w.clearance(p));
  EXPECT_GE(worst, kRadius - tolerance) << what << ": closest point " << worst << " m from an occupied voxel";
}

TEST(PlannerComponent, PlansAroundAWallReplansOnDeltasAndReportsStaleAndBadInputs) {
  const std::string dir = test_dir("planner-it");
  write_file(dir + "/planner.yaml",
             "processes:\n  - name: planner\n    components:\n      - type: dstar_planner\n"
             "        name: planner\n"
             "        parameters: {resolution: 0.2, safety_radius: 1.4, stale_after_s: 1.0, replan_period_s: 0.5}\n");

  rt::Context context;
  // The world: ground slab, a 4 m wide 6 m high wall between start and goal.
  World world;
  world.add_box({-2, -7, -0.2}, {12, 7, 0.0});
  world.add_box({5.0, -2.0, 0.0}, {5.4, 2.0, 6.0});
  rt::Publisher<kestrel_msg_dds__OctreeSnapshot_> snapshot_pub(context, rt::dds_topic_name("/map/snapshot"),
                                                                rt::Qos::map());
  rt::Publisher<kestrel_msg_dds__OctreeDelta_> delta_pub(context, rt::dds_topic_name("/map/delta"), rt::Qos::log());
  auto publish_snapshot = [&](uint64_t session, uint64_t sequence) {
    const octomap_mapper::OctreeSnapshot s = octomap_mapper::make_snapshot(world.tree, sequence, false);
    auto m = rt::make_message<kestrel_msg_dds__OctreeSnapshot_>();
    octomap_mapper::fill_snapshot_msg(*m, s, session, rt::Clock::wall_ns());
    snapshot_pub.publish(m);  // transient-local: the planner gets it when it joins
  };
  publish_snapshot(kSession, 1);
  Listener listener(context);
  const Eigen::Vector3d start(0, 0, 2.0), goal(10, 0, 2.0);
  OdomSource odom(context, start);

  Child launcher = spawn({kestrel_bin(), "launch", dir + "/planner.yaml"}, dir + "/launch.log");
  std::string out;
  ASSERT_EQ(run({kestrel_bin(), "goal", "10,0,2", "--timeout", "30"}, &out, 40), 0) << out;

  // 1. A valid path around the wall, clearance kept.
  std::vector<Eigen::Vector3d> path;
  ASSERT_TRUE(eventually(
      [&] {
        return listener.last().status == kestrel_msg_PlannerStatus_Constants_PATH_VALID &&
               listener.path_of_last(&path) && !path.empty();
      },
      30))
      << "last status " << int(listener.last().status) << " " << listener.last().detail << "\n"
      << read_file(launcher.log_path);
  const Seen first = listener.last();
  EXPECT_EQ(first.map_sequence, 1u);
  EXPECT_LT((path.front() - start).norm(), 0.3);
  EXPECT_LT((path.back() - goal).norm(), 0.3);
  // Smoothed samples: clearance is guaranteed per planning cell (docs/planning.md), so a sample
  // may be up to half a cell diagonal closer than the radius.
  expect_clearance(world, path, std::sqrt(3.0) / 2 * kRes + 1e-6, "first path");
  std::cout << "first plan: " << first.detail << ", " << path.size() << " samples, plan_ms " << first.plan_ms << "\n";

  // 2. A delta closes the side the path took: a new path (a replan on map sequence 2) avoids it.
  const Eigen::Vector3d* crossing = &path.front();
  for (const auto& p : path)
    if (std::abs(p.x() - 5.2) < std::abs(crossing->x() - 5.2)) crossing = &p;
  const double yc = crossing->y();
  const Eigen::Vector3d block_lo(4.6, yc - 1.0, 0.0), block_hi(5.8, yc + 1.0, 6.0);
  const auto records = world.add_box(block_lo, block_hi);
  std::chrono::steady_clock::time_point delta_sent;
  auto publish_delta = [&](uint64_t session, uint64_t sequence, const std::vector<octomap_mapper::LeafRecord>& leaves,
                           int64_t stamp_ns) {
    octomap_mapper::OctreeDelta d;
    d.sequence = sequence;
    d.resolution = kRes;
    d.records = leaves;
    auto m = rt::make_message<kestrel_msg_dds__OctreeDelta_>();
    octomap_mapper::fill_delta_msg(*m, d, session, stamp_ns);
    delta_pub.publish(m);
  };
  delta_sent = std::chrono::steady_clock::now();
  publish_delta(kSession, 2, records, rt::Clock::wall_ns() + 3600'000'000'000LL);  // unique newest stamp
  ASSERT_TRUE(eventually(
      [&] {
        const Seen s = listener.last();
        return s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID && s.map_sequence == 2 &&
               listener.path_of_last(&path) && !path.empty();
      },
      30))
      << "last status " << int(listener.last().status) << " " << listener.last().detail;
  const Seen second = listener.last();
  EXPECT_GT(second.replans, first.replans);
  expect_clearance(world, path, std::sqrt(3.0) / 2 * kRes + 1e-6, "replanned path");
  const Seen on_delta = listener.first_status(2);
  EXPECT_EQ(on_delta.status, kestrel_msg_PlannerStatus_Constants_PATH_VALID) << on_delta.detail;
  EXPECT_NE(on_delta.detail.find("trigger: delta"), std::string::npos) << on_delta.detail;
  std::cout << "replan after delta: " << on_delta.detail << ", plan_ms " << on_delta.plan_ms << ", delta publish -> status "
            << std::chrono::duration<double, std::milli>(listener.first_seen(2) - delta_sent).count() << " ms\n";

  // 2b. A sequence gap (delta 4 after 2): INPUTS_STALE with an empty path until a snapshot; the
  // snapshot of a new session (the same world) brings PATH_VALID back on its sequence.
  publish_delta(kSession, 4, {}, rt::Clock::wall_ns());
  ASSERT_TRUE(eventually(
      [&] {
        const Seen s = listener.last();
        return s.status == kestrel_msg_PlannerStatus_Constants_INPUTS_STALE &&
               s.detail.find("waiting for snapshot") != std::string::npos && listener.last_path().empty();
      },
      20))
      << listener.last().detail;
  std::cout << "after a gap: " << listener.last().detail << "\n";
  publish_snapshot(kSession + 1, 5);
  ASSERT_TRUE(eventually(
      [&] {
        const Seen s = listener.last();
        return s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID && s.map_sequence == 5 &&
               listener.path_of_last(&path) && !path.empty();
      },
      30))
      << listener.last().detail;
  expect_clearance(world, path, std::sqrt(3.0) / 2 * kRes + 1e-6, "path after resync");

  // 3. Odometry stops: INPUTS_STALE with an empty path within ~1.5 s.
  odom.set_enabled(false);
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(eventually(
      [&] {
        return listener.last().status == kestrel_msg_PlannerStatus_Constants_INPUTS_STALE &&
               listener.last_path().empty();
      },
      10))
      << listener.last().detail;
  const double stale_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "INPUTS_STALE after " << stale_s << " s: " << listener.last().detail << "\n";
  EXPECT_LT(stale_s, 3.0) << "stale_after_s is 1.0";

  // 4. A NaN goal: the process survives and the status names the rejected goal.
  odom.set_enabled(true);
  ASSERT_EQ(run({kestrel_bin(), "goal", "nan,0,2", "--timeout", "20"}, &out, 30), 0) << out;
  ASSERT_TRUE(eventually(
      [&] {
        const Seen s = listener.last();
        return s.status == kestrel_msg_PlannerStatus_Constants_NO_GOAL &&
               s.detail.find("goal rejected") != std::string::npos && listener.last_path().empty();
      },
      20))
      << listener.last().detail << "\n" << read_file(launcher.log_path);
  EXPECT_EQ(kill(launcher.pid, 0), 0) << "launcher alive";
  // ... and still plans afterwards.
  ASSERT_EQ(run({kestrel_bin(), "goal", "10,0,2", "--timeout", "20"}, &out, 30), 0) << out;
  ASSERT_TRUE(eventually(
      [&] { return listener.last().status == kestrel_msg_PlannerStatus_Constants_PATH_VALID; }, 20))
      << listener.last().detail;

  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 15), 0) << read_file(launcher.log_path);
}

}  // namespace
}  // namespace kestrel::test
