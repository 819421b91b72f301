// `kestrel ground` live mode against DDS publishers in this process: odometry, paths, planner
// status and a map snapshot reach the server (checked over HTTP /api/state and WebSocket), and a
// goal sent by a browser appears on /goal_pose.
#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <mutex>
#include <octomap/OcTree.h>
#include <regex>

#include "../../components/ground_station/test/ws_test_client.h"
#include "kestrel/octomap_mapper/octree_delta.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/msgs.h"
#include "kestrel/rt/node.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "map_messages.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

using nlohmann::json;

nav_msgs_msg_dds__Path_* fill_path(nav_msgs_msg_dds__Path_& p, const std::vector<std::array<double, 3>>& pts) {
  rt::set_string(p.header.frame_id, "map");
  rt::resize_sequence(p.poses, pts.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    p.poses._buffer[i].pose.position.x = pts[i][0];
    p.poses._buffer[i].pose.position.y = pts[i][1];
    p.poses._buffer[i].pose.position.z = pts[i][2];
    p.poses._buffer[i].pose.orientation.w = 1;
  }
  return &p;
}

TEST(GroundLive, ShowsPosePathAndMapFromDdsAndPublishesBrowserGoals) {
  const std::string log = ::testing::TempDir() + "/ground_live_" + std::to_string(getpid()) + ".log";
  Child ground = spawn({kestrel_bin(), "ground", "--port", "0", "--bind", "127.0.0.1"}, log);
  int port = 0;
  ASSERT_TRUE(eventually(
      [&] {
        std::smatch m;
        const std::string text = read_file(log);
        if (!std::regex_search(text, m, std::regex("serving http://127\\.0\\.0\\.1:([0-9]+)/"))) return false;
        port = std::stoi(m[1]);
        return true;
      },
      20))
      << read_file(log);

  rt::Context context;
  rt::Publisher<nav_msgs_msg_dds__Odometry_> odom(context, rt::dds_topic_name("/odom"), rt::Qos::state());
  rt::Publisher<nav_msgs_msg_dds__Path_> path(context, rt::dds_topic_name("/planner/path"), rt::Qos::state());
  rt::Publisher<nav_msgs_msg_dds__Path_> path_raw(context, rt::dds_topic_name("/planner/path_raw"), rt::Qos::state());
  rt::Publisher<kestrel_msg_dds__PlannerStatus_> status(context, rt::dds_topic_name("/planner/status"),
                                                        rt::Qos::state());
  rt::Publisher<kestrel_msg_dds__OctreeSnapshot_> snapshot(context, rt::dds_topic_name("/map/snapshot"),
                                                           rt::Qos::map());
  octomap::OcTree tree(0.2);
  for (int i = 0; i < 10; ++i) tree.updateNode(octomap::point3d(0.1f + 0.2f * i, 1.1f, 0.1f), true);
  auto snap = rt::make_message<kestrel_msg_dds__OctreeSnapshot_>();
  octomap_mapper::fill_snapshot_msg(*snap, octomap_mapper::make_snapshot(tree, 1, false), 7, 1);
  snapshot.publish(snap);  // transient local: the ground station gets it when it joins

  std::mutex mutex;
  std::vector<std::array<double, 3>> goals;
  rt::Strand strand("test", context.participant());
  rt::Subscription<geometry_msgs_msg_dds__PoseStamped_> goal_sub(
      context, rt::dds_topic_name("/goal_pose"), rt::Qos::events(), &strand,
      [&](const rt::MessagePtr<geometry_msgs_msg_dds__PoseStamped_>& g) {
        std::lock_guard<std::mutex> l(mutex);
        goals.push_back({g->pose.position.x, g->pose.position.y, g->pose.position.z});
      });

  json state;
  double t = 1000;
  const bool arrived = eventually(
      [&] {
        auto o = rt::make_message<nav_msgs_msg_dds__Odometry_>();
        t += 0.1;
        o->header.stamp.sec = static_cast<int32_t>(t);
        o->header.stamp.nanosec = static_cast<uint32_t>((t - static_cast<int32_t>(t)) * 1e9);
        o->pose.pose.position.x = t - 1000;
        o->pose.pose.position.z = 2;
        o->pose.pose.orientation.w = 1;
        odom.publish(o);
        auto p = rt::make_message<nav_msgs_msg_dds__Path_>();
        fill_path(*p, {{0, 0, 2}, {1, 0, 2}, {2, 0, 2}});
        path.publish(p);
        auto r = rt::make_message<nav_msgs_msg_dds__Path_>();
        fill_path(*r, {{0, 0, 2}, {2, 0, 2}});
        path_raw.publish(r);
        auto st = rt::make_message<kestrel_msg_dds__PlannerStatus_>();
        st->status = kestrel_msg_PlannerStatus_Constants_PATH_VALID;
        rt::set_string(st->detail, "test plan");
        st->goal.x = 2;
        st->goal.y = -0.5;
        st->goal.z = 2;
        st->length_m = 2;
        st->replans = 3;
        status.publish(st);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        state = json::parse(ground::test_util::http_get(static_cast<uint16_t>(port), "/api/state").second, nullptr,
                            false);
        return state.is_object() && state.value("voxels", 0) == 10 && state.value("trajectory_points", 0) >= 2 &&
               state.value("smoothed_path_points", 0) == 3 && state.value("raw_path_points", 0) == 2;
      },
      30);
  ASSERT_TRUE(arrived) << state.dump() << "\n" << read_file(log);
  EXPECT_NEAR(state.value("voxel_size", 0.0), 0.2, 1e-9);

  ground::test_util::TestClient browser(static_cast<uint16_t>(port));
  // The connect snapshot sends the voxels before the pose.
  auto voxels = browser.wait_voxels();
  ASSERT_TRUE(voxels) << "no voxel frame";
  auto pose = browser.wait_json("pose");
  ASSERT_TRUE(pose) << "no pose frame";
  EXPECT_NEAR((*pose)["p"][2].get<double>(), 2.0, 1e-9);
  // The planner's own goal comes back with its status: what a browser checks a goal against.
  auto planner = browser.wait_json("planner");
  ASSERT_TRUE(planner) << "no planner status";
  EXPECT_EQ((*planner)["status"]["state"], "path_valid") << planner->dump();
  EXPECT_EQ((*planner)["status"]["detail"], "test plan");
  EXPECT_EQ((*planner)["status"]["replans"], 3);
  EXPECT_EQ((*planner)["status"]["goal"], json::array({2.0, -0.5, 2.0})) << planner->dump();
  browser.send(R"({"type":"set_goal","x":4.5,"y":-1.25,"z":2})");
  ASSERT_TRUE(eventually(
      [&] {
        std::lock_guard<std::mutex> l(mutex);
        return !goals.empty();
      },
      20))
      << read_file(log);
  {
    std::lock_guard<std::mutex> l(mutex);
    EXPECT_DOUBLE_EQ(goals[0][0], 4.5);
    EXPECT_DOUBLE_EQ(goals[0][1], -1.25);
    EXPECT_DOUBLE_EQ(goals[0][2], 2.0);
  }
  browser.close();
  kill(ground.pid, SIGTERM);
  EXPECT_EQ(wait_exit(ground, 15), 0) << read_file(log);
  strand.stop();
}

}  // namespace
}  // namespace kestrel::test
