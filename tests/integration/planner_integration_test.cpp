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
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();  // the goal planned to (the snapped cell on fallback)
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
                  last_.goal = Eigen::Vector3d(m->goal.x, m->goal.y, m->goal.z);
                  if (first_seen_.emplace(m->map_sequence, std::chrono::steady_clock::now()).second)
                    first_status_[m->map_sequence] = last_;
                  ++count_;
                }),
        path_(context, rt::dds_topic_name("/planner/path"), rt::Qos::state(), &strand_,
              [this](const rt::MessagePtr<PathMsg>& m) {
                std::lock_guard<std::mutex> l(mutex_);
                paths_[rt::to_ns(m->header.stamp)] = rt::path_points(*m, "planner/path");
                last_path_ = paths_[rt::to_ns(m->header.stamp)];
                if (!last_path_.empty()) ends_.push_back({last_path_.front(), last_path_.back()});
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
  /// First and last point of every non-empty path received, in arrival order.
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> path_ends() {
    std::lock_guard<std::mutex> l(mutex_);
    return ends_;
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
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> ends_;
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
        if (enabled_) publish_at(position_, rt::Clock::wall_ns());
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  ~OdomSource() {
    stop_ = true;
    thread_.join();
  }
  void set_enabled(bool e) { enabled_ = e; }
  /// One extra sample with a chosen stamp (late, duplicate or replayed deliveries).
  void publish_at(const Eigen::Vector3d& p, int64_t stamp_ns) {
    auto m = rt::make_message<nav_msgs_msg_dds__Odometry_>();
    rt::fill_header(m->header, stamp_ns, "odom");
    rt::set_string(m->child_frame_id, "base_link");
    rt::fill_pose(m->pose.pose, Eigen::Isometry3d(Eigen::Translation3d(p)));
    pub_.publish(m);
  }

 private:
  rt::Publisher<nav_msgs_msg_dds__Odometry_> pub_;
  Eigen::Vector3d position_;
  std::atomic<bool> enabled_{true}, stop_{false};
  std::thread thread_;
};

// The mapper's side: snapshots (transient-local, the planner gets the last one when it joins)
// and deltas of a session.
class MapSource {
 public:
  MapSource(rt::Context& context, const World& world)
      : world_(world),
        snapshot_pub_(context, rt::dds_topic_name("/map/snapshot"), rt::Qos::map()),
        delta_pub_(context, rt::dds_topic_name("/map/delta"), rt::Qos::log()) {}
  void snapshot(uint64_t session, uint64_t sequence) {
    const octomap_mapper::OctreeSnapshot s = octomap_mapper::make_snapshot(world_.tree, sequence, false);
    auto m = rt::make_message<kestrel_msg_dds__OctreeSnapshot_>();
    octomap_mapper::fill_snapshot_msg(*m, s, session, rt::Clock::wall_ns());
    snapshot_pub_.publish(m);
  }
  void delta(uint64_t session, uint64_t sequence, const std::vector<octomap_mapper::LeafRecord>& leaves,
             int64_t stamp_ns) {
    octomap_mapper::OctreeDelta d;
    d.sequence = sequence;
    d.resolution = kRes;
    d.records = leaves;
    auto m = rt::make_message<kestrel_msg_dds__OctreeDelta_>();
    octomap_mapper::fill_delta_msg(*m, d, session, stamp_ns);
    delta_pub_.publish(m);
  }

 private:
  const World& world_;
  rt::Publisher<kestrel_msg_dds__OctreeSnapshot_> snapshot_pub_;
  rt::Publisher<kestrel_msg_dds__OctreeDelta_> delta_pub_;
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
  MapSource map(context, world);
  map.snapshot(kSession, 1);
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
  const auto delta_sent = std::chrono::steady_clock::now();
  map.delta(kSession, 2, records, rt::Clock::wall_ns() + 3600'000'000'000LL);  // unique newest stamp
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
  map.delta(kSession, 4, {}, rt::Clock::wall_ns());
  ASSERT_TRUE(eventually(
      [&] {
        const Seen s = listener.last();
        return s.status == kestrel_msg_PlannerStatus_Constants_INPUTS_STALE &&
               s.detail.find("waiting for snapshot") != std::string::npos && listener.last_path().empty();
      },
      20))
      << listener.last().detail;
  std::cout << "after a gap: " << listener.last().detail << "\n";
  map.snapshot(kSession + 1, 5);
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

// --- bad input: goals outside the map or in obstacles, old and duplicate stamps -----------------
// Each case: a fresh `kestrel launch` of the planner, the wall world plus a solid block, odometry
// at kStart, goals published by this process with stamps it chooses.
constexpr double kSnapTol = 0.3;  // path end / start vs the cell centre used (a cell diagonal is 0.35)
const Eigen::Vector3d kStart(0, 0, 2.0), kGoal(10, 0, 2.0);

class PlannerBadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test_dir("planner-bad");
    // stale_after_s 5: the stamp cases pause the odometry stream for a while without going stale;
    // obstacle_hold_s 0: a freed cell would be free at once, so a wrongly applied delta shows.
    write_file(dir_ + "/planner.yaml",
               "processes:\n  - name: planner\n    components:\n      - type: dstar_planner\n"
               "        name: planner\n"
               "        parameters: {resolution: 0.2, safety_radius: 1.4, stale_after_s: 5.0, replan_period_s: 0.5,\n"
               "                     max_goal_outside_m: 5.0, obstacle_hold_s: 0.0}\n");
    world_.add_box({-2, -7, -0.2}, {12, 7, 0.0});
    world_.add_box({5.0, -2.0, 0.0}, {5.4, 2.0, 6.0});
    // A solid 3 m block: its centre is 2.9 m from the nearest free cell, beyond snap_radius 2.
    world_.add_box(kBlockLo, kBlockHi);
    map_ = std::make_unique<MapSource>(context_, world_);
    map_->snapshot(kSession, 1);
    listener_ = std::make_unique<Listener>(context_);
    odom_ = std::make_unique<OdomSource>(context_, kStart);
    launcher_ = spawn({kestrel_bin(), "launch", dir_ + "/planner.yaml"}, dir_ + "/launch.log");
    ASSERT_TRUE(goal_pub_.wait_for_remote_subscribers(1, 30)) << read_file(launcher_.log_path);
  }
  void TearDown() override {
    if (launcher_.pid <= 0) return;
    EXPECT_EQ(kill(launcher_.pid, 0), 0) << "the planner process died";
    kill(launcher_.pid, SIGINT);
    EXPECT_EQ(wait_exit(launcher_, 15), 0) << read_file(launcher_.log_path);
  }
  void send_goal(const Eigen::Vector3d& g, int64_t stamp_ns) {
    auto m = rt::make_message<geometry_msgs_msg_dds__PoseStamped_>();
    rt::fill_header(m->header, stamp_ns, "map");
    rt::fill_pose(m->pose, Eigen::Isometry3d(Eigen::Translation3d(g)));
    goal_pub_.publish(m);
  }
  // Waits for a status satisfying `pred` whose path (same source stamp) arrived too.
  ::testing::AssertionResult wait_status(const std::function<bool(const Seen&)>& pred, double timeout_s,
                                         std::vector<Eigen::Vector3d>* path = nullptr) {
    std::vector<Eigen::Vector3d> p;
    if (eventually([&] { return pred(listener_->last()) && listener_->path_of_last(&p); }, timeout_s)) {
      if (path) *path = p;
      return ::testing::AssertionSuccess();
    }
    const Seen s = listener_->last();
    return ::testing::AssertionFailure() << "last status " << int(s.status) << " '" << s.detail << "' map_sequence "
                                         << s.map_sequence << "\n"
                                         << read_file(launcher_.log_path);
  }
  static bool has(const Seen& s, const std::string& text) { return s.detail.find(text) != std::string::npos; }
  // PATH_VALID to kGoal from `start`: the baseline every case starts from.
  void expect_plan_from(const Eigen::Vector3d& start, std::vector<Eigen::Vector3d>* path) {
    ASSERT_TRUE(wait_status(
        [&](const Seen& s) {
          std::vector<Eigen::Vector3d> p;
          return s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID && listener_->path_of_last(&p) &&
                 !p.empty() && (p.front() - start).norm() < kSnapTol && (p.back() - kGoal).norm() < kSnapTol;
        },
        30, path));
  }

  const Eigen::Vector3d kBlockLo{8.5, -6.5, 0.0}, kBlockHi{11.5, -3.5, 3.0};
  std::string dir_;
  rt::Context context_;
  World world_;
  std::unique_ptr<MapSource> map_;
  std::unique_ptr<Listener> listener_;
  std::unique_ptr<OdomSource> odom_;
  rt::Publisher<geometry_msgs_msg_dds__PoseStamped_> goal_pub_{context_, rt::dds_topic_name("/goal_pose"),
                                                               rt::Qos::events()};
  Child launcher_;
};

TEST_F(PlannerBadInput, GoalOutsideTheMapIsRejectedNamingGoalAndLimitAndALaterGoalPlans) {
  send_goal(kGoal, rt::Clock::wall_ns());
  std::vector<Eigen::Vector3d> path;
  ASSERT_NO_FATAL_FAILURE(expect_plan_from(kStart, &path));
  const size_t paths_before = listener_->path_ends().size();

  // 18 m beyond the map's x extent (12 m), the limit is 5 m: rejected, the old goal dropped.
  const Eigen::Vector3d far(30, 0, 2);
  send_goal(far, rt::Clock::wall_ns());
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) {
        return s.status == kestrel_msg_PlannerStatus_Constants_NO_GOAL && has(s, "goal rejected") &&
               listener_->last_path().empty();
      },
      20));
  const Seen rejected = listener_->last();
  EXPECT_TRUE(has(rejected, "(30, 0, 2) is 18 m outside the map")) << rejected.detail;
  EXPECT_TRUE(has(rejected, "max_goal_outside_m 5")) << rejected.detail;
  std::cout << "goal outside: " << rejected.detail << "\n";
  const auto ends = listener_->path_ends();
  for (size_t i = paths_before; i < ends.size(); ++i)
    EXPECT_GT((ends[i].second - far).norm(), 10.0) << "a path towards the rejected goal was published";

  // 3 m outside (within the limit): planned, the grid grows to cover it.
  const Eigen::Vector3d near(15, 0, 2);
  send_goal(near, rt::Clock::wall_ns());
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) {
        std::vector<Eigen::Vector3d> p;
        return s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID && listener_->path_of_last(&p) &&
               !p.empty() && (p.back() - near).norm() < kSnapTol;
      },
      30, &path));
  expect_clearance(world_, path, std::sqrt(3.0) / 2 * kRes + 1e-6, "path to a goal just outside the map");
  EXPECT_FALSE(has(listener_->last(), "rejected")) << listener_->last().detail;
}

TEST_F(PlannerBadInput, GoalInsideAnObstacleSnapsToTheNearestFreeCellOrIsRefused) {
  // Inside the 0.4 m wall: the nearest free cell (1.4 m clearance) is ~1.7 m away, within
  // snap_radius 2 -> GOAL_IN_OBSTACLE with a path to that cell, which the status names.
  const Eigen::Vector3d in_wall(5.2, 0, 3);
  send_goal(in_wall, rt::Clock::wall_ns());
  std::vector<Eigen::Vector3d> path;
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) {
        std::vector<Eigen::Vector3d> p;
        return s.status == kestrel_msg_PlannerStatus_Constants_GOAL_IN_OBSTACLE && listener_->path_of_last(&p) &&
               !p.empty();
      },
      30, &path));
  const Seen snapped = listener_->last();
  std::cout << "goal in the wall: " << snapped.detail << ", planned to (" << snapped.goal.transpose() << ")\n";
  EXPECT_TRUE(has(snapped, "fallback to nearest free cell")) << snapped.detail;
  EXPECT_GT((snapped.goal - in_wall).norm(), 1.4) << "the status must name the cell used, not the request";
  EXPECT_LE((snapped.goal - in_wall).norm(), 2.0 + std::sqrt(3.0) / 2 * kRes) << "snap_radius from the goal cell";
  EXPECT_GT(world_.clearance(snapped.goal), kRadius - 1e-6) << "the snapped goal (a cell centre) keeps the clearance";
  EXPECT_LT((path.back() - snapped.goal).norm(), kSnapTol);
  EXPECT_LT((path.front() - kStart).norm(), kSnapTol);
  expect_clearance(world_, path, std::sqrt(3.0) / 2 * kRes + 1e-6, "path to the snapped goal");

  // The centre of the solid block: no free cell within snap_radius -> refused, empty path.
  const Eigen::Vector3d in_block = (kBlockLo + kBlockHi) / 2;
  send_goal(in_block, rt::Clock::wall_ns());
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) {
        return s.status == kestrel_msg_PlannerStatus_Constants_GOAL_IN_OBSTACLE &&
               (s.goal - in_block).norm() < 1e-6 && listener_->last_path().empty();
      },
      30));
  std::cout << "goal in the block: " << listener_->last().detail << "\n";

  // A free goal plans again.
  send_goal(kGoal, rt::Clock::wall_ns());
  ASSERT_NO_FATAL_FAILURE(expect_plan_from(kStart, &path));
}

TEST_F(PlannerBadInput, OldAndDuplicateOdometryStampsDoNotMoveTheStart) {
  send_goal(kGoal, rt::Clock::wall_ns());
  std::vector<Eigen::Vector3d> path;
  ASSERT_NO_FATAL_FAILURE(expect_plan_from(kStart, &path));

  // The stream pauses; its last pose is kStart at t. Then a pose 3 m away with the same stamp and
  // one stamped 2 s earlier: both would be a "start moved" replan if taken.
  const Eigen::Vector3d elsewhere(0, 3, 2);
  odom_->set_enabled(false);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  const int64_t t = rt::Clock::wall_ns();
  const size_t paths_before = listener_->path_ends().size();
  const uint64_t replans = listener_->last().replans;
  odom_->publish_at(kStart, t);
  odom_->publish_at(elsewhere, t);
  odom_->publish_at(elsewhere, t - 2'000'000'000LL);
  // Two periodic replans (0.5 s) later the three samples (ms on loopback) have been handled.
  ASSERT_TRUE(wait_status([&](const Seen& s) { return s.replans >= replans + 2; }, 4.5, &path));
  const Seen after = listener_->last();
  ASSERT_EQ(after.status, kestrel_msg_PlannerStatus_Constants_PATH_VALID) << after.detail;
  ASSERT_FALSE(path.empty());
  EXPECT_LT((path.front() - kStart).norm(), kSnapTol) << "the plan's start moved to an old pose";
  EXPECT_TRUE(has(after, "ignored: 2 odometry (stamp not newer)")) << after.detail;
  const auto ends = listener_->path_ends();
  for (size_t i = paths_before; i < ends.size(); ++i)
    EXPECT_GT((ends[i].first - elsewhere).norm(), 1.0) << "a path was planned from the old or duplicate pose";
  std::cout << "old/duplicate odometry: " << listener_->last().detail << "\n";

  // No odometry for stale_after_s: INPUTS_STALE. A source that restarted with an older clock is
  // then taken (holding forever on a stale stamp would be worse): the plan starts at its pose.
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) { return s.status == kestrel_msg_PlannerStatus_Constants_INPUTS_STALE; }, 15));
  odom_->publish_at(elsewhere, t - 10'000'000'000LL);
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) {
        std::vector<Eigen::Vector3d> p;
        return s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID && listener_->path_of_last(&p) &&
               !p.empty() && (p.front() - elsewhere).norm() < kSnapTol;
      },
      4.5));
  odom_->set_enabled(true);  // newer stamps: taken
  ASSERT_NO_FATAL_FAILURE(expect_plan_from(kStart, &path));
}

TEST_F(PlannerBadInput, DuplicateDeltaIsDroppedAndAnOlderStampedDeltaIsAppliedInSequence) {
  send_goal(kGoal, rt::Clock::wall_ns());
  std::vector<Eigen::Vector3d> path;
  ASSERT_NO_FATAL_FAILURE(expect_plan_from(kStart, &path));

  // Delta 2 closes the side of the wall the path used.
  const Eigen::Vector3d* crossing = &path.front();
  for (const auto& p : path)
    if (std::abs(p.x() - 5.2) < std::abs(crossing->x() - 5.2)) crossing = &p;
  const double yc = crossing->y();
  const auto block = world_.add_box({4.6, yc - 1.0, 0.0}, {5.8, yc + 1.0, 6.0});
  const int64_t t = rt::Clock::wall_ns();
  map_->delta(kSession, 2, block, t);
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) { return s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID && s.map_sequence == 2; },
      30, &path));
  expect_clearance(world_, path, std::sqrt(3.0) / 2 * kRes + 1e-6, "path after delta 2");
  const int64_t source_2 = listener_->last().source_ns;

  // A second delta 2 that says the opposite (the block is free). Applied, the short way through
  // the block would be back; dropped, the grid keeps the block.
  auto freed = block;
  for (auto& r : freed) r.log_odds = -2.0f;
  map_->delta(kSession, 2, freed, t);
  // Delta 3, stamped 10 s before delta 2: next in sequence, so applied (a pillar away from the path).
  const auto pillar = world_.add_box({1.0, -5.0, 0.0}, {1.4, -4.6, 4.0});
  map_->delta(kSession, 3, pillar, t - 10'000'000'000LL);
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) { return s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID && s.map_sequence == 3; },
      30, &path));
  expect_clearance(world_, path, std::sqrt(3.0) / 2 * kRes + 1e-6, "path after the duplicate delta");
  EXPECT_GE(listener_->last().source_ns, source_2) << "source_stamp went backwards with the older delta";
  // Two periodic replans later, again: the grid, not only the first plan on it, kept the block.
  const uint64_t replans = listener_->last().replans;
  ASSERT_TRUE(wait_status([&](const Seen& s) { return s.replans >= replans + 2; }, 10, &path));
  expect_clearance(world_, path, std::sqrt(3.0) / 2 * kRes + 1e-6, "periodic replan after the duplicate delta");
  EXPECT_TRUE(has(listener_->last(), "ignored: 1 delta (duplicate sequence)")) << listener_->last().detail;
  std::cout << "duplicate delta: " << listener_->last().detail << "\n";
}

TEST_F(PlannerBadInput, OldAndDuplicateGoalStampsDoNotReplaceTheNewestGoal) {
  const int64_t t = rt::Clock::wall_ns();
  send_goal(kGoal, t);
  std::vector<Eigen::Vector3d> path;
  ASSERT_NO_FATAL_FAILURE(expect_plan_from(kStart, &path));

  // A goal stamped 5 s earlier (late delivery) and another with the current goal's stamp: ignored.
  const Eigen::Vector3d late(10, 3, 2), same_stamp(9, -1, 4);
  const uint64_t replans = listener_->last().replans;
  send_goal(late, t - 5'000'000'000LL);
  send_goal(same_stamp, t);
  // Each goal, taken or ignored, replans at once; one periodic replan more and both were handled.
  ASSERT_TRUE(wait_status([&](const Seen& s) { return s.replans >= replans + 3; }, 20, &path));
  const Seen after = listener_->last();
  ASSERT_EQ(after.status, kestrel_msg_PlannerStatus_Constants_PATH_VALID) << after.detail;
  ASSERT_FALSE(path.empty());
  EXPECT_LT((after.goal - kGoal).norm(), 1e-6) << "the status names another goal";
  EXPECT_LT((path.back() - kGoal).norm(), kSnapTol);
  EXPECT_TRUE(has(after, "ignored: 2 goal (stamp not newer)")) << after.detail;
  std::cout << "old/duplicate goals: " << listener_->last().detail << "\n";

  // Unstamped goals (a mission's goal sequence publishes stamp 0) are always taken.
  send_goal(late, 0);
  ASSERT_TRUE(wait_status(
      [&](const Seen& s) {
        std::vector<Eigen::Vector3d> p;
        return s.status == kestrel_msg_PlannerStatus_Constants_PATH_VALID && (s.goal - late).norm() < 1e-6 &&
               listener_->path_of_last(&p) && !p.empty() && (p.back() - late).norm() < kSnapTol;
      },
      20));
  // A newer stamp is taken.
  send_goal(kGoal, t + 1);
  ASSERT_NO_FATAL_FAILURE(expect_plan_from(kStart, &path));
}

}  // namespace
}  // namespace kestrel::test
