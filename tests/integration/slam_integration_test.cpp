// graph_slam end to end: a real `kestrel launch` child runs the component; this process plays
// the camera (frames rendered along four_trees' trajectory, published in lockstep: the next
// frame only after the /slam/pose of the previous one) and checks /slam/pose against the
// rendered ground truth, map -> odom on /tf, a growing /slam/graph, the stage timings, and
// that a corrupt frame is dropped and reported instead of crashing the process. Persistence:
// the map is autosaved every keyframe, the first process is SIGKILLed (no shutdown hook runs),
// a second process reloads the file and relocalises from a start pose in the middle of the
// excerpt (not the map origin), then saves on a clean SIGINT shutdown.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "kestrel/rt/clock.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/trajectory.h"
#include "kestrel/stereo_sim/world.h"
#include "camera_player.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using PoseStamped = geometry_msgs_msg_dds__PoseStamped_;
using Tf = tf2_msgs_msg_dds__TFMessage_;
using Graph = kestrel_msg_dds__Graph_;

// Transient-local like the writer, but a deeper reader queue so no intermediate graph is lost.
rt::Qos graph_qos() {
  rt::Qos q = rt::Qos::map();
  q.depth = 100;
  return q;
}

struct Peer {
  rt::Context context;
  rt::Strand strand{"slam-test", context.participant()};
  std::mutex mutex;
  std::map<int64_t, Eigen::Isometry3d> pose;
  std::map<int64_t, Eigen::Isometry3d> map_odom;
  std::string pose_frame, tf_parent, tf_child;
  std::vector<size_t> graph_nodes;
  rt::MessagePtr<Graph> last_graph;
  rt::Publisher<Frame> frames{context, "rt/stereo/frame", rt::Qos::state()};
  StatsWatcher stats{context, &strand, "graph_slam"};
  std::unique_ptr<rt::Subscription<PoseStamped>> pose_sub;
  std::unique_ptr<rt::Subscription<Tf>> tf_sub;
  std::unique_ptr<rt::Subscription<Graph>> graph_sub;

  Peer() {
    pose_sub = std::make_unique<rt::Subscription<PoseStamped>>(
        context, "rt/slam/pose", rt::Qos::state(), &strand, [this](const rt::MessagePtr<PoseStamped>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          pose[rt::to_ns(m->header.stamp)] = rt::to_isometry(m->pose, "slam/pose");
          pose_frame = rt::get_string(m->header.frame_id);
        });
    tf_sub = std::make_unique<rt::Subscription<Tf>>(
        context, "rt/tf", rt::Qos::state(), &strand, [this](const rt::MessagePtr<Tf>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          if (m->transforms._length != 1) return;
          const auto& t = m->transforms._buffer[0];
          tf_parent = rt::get_string(t.header.frame_id);
          tf_child = rt::get_string(t.child_frame_id);
          map_odom[rt::to_ns(t.header.stamp)] = rt::to_isometry(t.transform, "tf");
        });
    graph_sub = std::make_unique<rt::Subscription<Graph>>(
        context, "rt/slam/graph", graph_qos(), &strand, [this](const rt::MessagePtr<Graph>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          graph_nodes.push_back(m->nodes._length);
          last_graph = m;
        });
  }
  ~Peer() {
    graph_sub.reset();
    tf_sub.reset();
    pose_sub.reset();
    strand.stop();
  }
  bool has_pose(int64_t stamp) {
    std::lock_guard<std::mutex> lock(mutex);
    return pose.count(stamp) > 0;
  }
};

TEST(GraphSlamComponent, TracksARenderedSequenceOverDdsAndSurvivesACorruptFrame) {
  const std::string dir = test_dir("slam-it");
  constexpr int kFrames = 30;
  const int64_t epoch_ns = 1'000'000'000'000LL;
  // 2 s into the trajectory: already moving.
  const RenderedExcerpt excerpt = render_excerpt("four_trees", kFrames, /*start_s=*/2.0, /*rate_hz=*/5.0);
  const std::vector<Eigen::Isometry3d>& truth = excerpt.truth;

  const std::string map_path = dir + "/map.kslam";
  write_file(dir + "/slam.yaml",
             "processes:\n  - name: slam\n    components:\n      - type: graph_slam\n        name: slam\n"
             "        parameters: {qos: state, map_path: \"" + map_path + "\", keyframe_translation_m: 0.4,"
             " autosave_keyframes: 1}\n");
  Peer peer;
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/slam.yaml"}, dir + "/launch.log");
  ASSERT_TRUE(peer.frames.wait_for_remote_subscribers(1, 60)) << read_file(launcher.log_path);
  ASSERT_TRUE(eventually([&] { return !peer.stats.status().empty(); }, 30)) << read_file(launcher.log_path);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // our readers match the volatile writers

  std::vector<int64_t> stamps;
  for (double t : excerpt.t) stamps.push_back(epoch_ns + static_cast<int64_t>(std::llround(t * 1e9)));
  ASSERT_NO_FATAL_FAILURE(play_lockstep(
      peer.frames, excerpt, stamps, kFrames / 2, [&](int64_t stamp) { return peer.has_pose(stamp); }, peer.stats,
      launcher.log_path));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // one more stats period
  const std::string status = peer.stats.status();
  size_t final_nodes = 0;
  {
    std::lock_guard<std::mutex> lock(peer.mutex);
    final_nodes = peer.graph_nodes.empty() ? 0 : peer.graph_nodes.back();
  }
  // The autosave of the last keyframe is logged after its graph went out: wait for that line.
  const std::string saved_line = "(" + std::to_string(final_nodes) + " nodes";
  ASSERT_TRUE(eventually([&] { return read_file(launcher.log_path).find(saved_line) != std::string::npos; }, 20))
      << read_file(launcher.log_path);
  kill(-launcher.pid, SIGKILL);  // crash: shutdown() never runs, only the autosaved file survives
  EXPECT_EQ(wait_exit(launcher, 30), 128 + SIGKILL) << read_file(launcher.log_path);
  const std::string log = read_file(launcher.log_path);
  EXPECT_NE(log.find("dropped frame 1000"), std::string::npos) << log;
  EXPECT_NE(log.find("map saved (autosave)"), std::string::npos) << log;
  EXPECT_EQ(log.find("map saved (shutdown)"), std::string::npos) << "SIGKILL: no shutdown save\n" << log;
  EXPECT_FALSE(read_file(map_path).empty()) << "map autosaved before the kill";
  EXPECT_FALSE(std::ifstream(map_path + ".tmp").good()) << "no half-written temporary left behind";
  EXPECT_NE(status.find("frames 30"), std::string::npos) << status;
  EXPECT_NE(status.find("dropped 1"), std::string::npos) << status;

  peer.strand.drain();
  {
  std::lock_guard<std::mutex> lock(peer.mutex);
  EXPECT_EQ(peer.pose_frame, "map");
  EXPECT_EQ(peer.tf_parent, "map");
  EXPECT_EQ(peer.tf_child, "odom");
  double path_m = 0, max_error = 0;
  for (int k = 0; k < kFrames; ++k) {
    SCOPED_TRACE("frame " + std::to_string(k));
    ASSERT_EQ(peer.pose.count(stamps[k]), 1u);
    ASSERT_EQ(peer.map_odom.count(stamps[k]), 1u) << "map -> odom with the frame's stamp";
    const Eigen::Isometry3d& T = peer.pose[stamps[k]];
    ASSERT_TRUE(T.matrix().allFinite());
    ASSERT_TRUE(peer.map_odom[stamps[k]].matrix().allFinite());
    if (k > 0) path_m += (truth[k].translation() - truth[k - 1].translation()).norm();
    // map = odom = the base at the first frame (no loop in this short excerpt, VO starts at identity).
    const Eigen::Vector3d expected = (truth.front().inverse() * truth[k]).translation();
    max_error = std::max(max_error, (T.translation() - expected).norm());
  }
  ASSERT_FALSE(peer.graph_nodes.empty()) << "/slam/graph after each keyframe";
  for (size_t i = 1; i < peer.graph_nodes.size(); ++i) EXPECT_GT(peer.graph_nodes[i], peer.graph_nodes[i - 1]);
  ASSERT_TRUE(peer.last_graph);
  const Graph& g = *peer.last_graph;
  EXPECT_STREQ(g.header.frame_id, "map");
  size_t odometry_edges = 0;
  for (uint32_t i = 0; i < g.edges._length; ++i)
    odometry_edges += g.edges._buffer[i].type == kestrel_msg_GraphEdge_Constants_ODOMETRY ? 1 : 0;
  EXPECT_EQ(odometry_edges + 1, g.nodes._length) << "a chain of odometry edges";
  for (uint32_t i = 0; i < g.nodes._length; ++i) {
    EXPECT_EQ(g.nodes._buffer[i].id, static_cast<int64_t>(i));
    EXPECT_TRUE(rt::to_isometry(g.nodes._buffer[i].pose, "graph").matrix().allFinite());
  }
  const std::map<std::string, double> median_ms = peer.stats.median_ms();
  for (const char* stage : {"keypoint_detection", "descriptor_extraction", "signature_creation", "loop_closure",
                            "optimization", "slam_total", "vo", "total"})
    EXPECT_EQ(median_ms.count(stage), 1u) << stage;
  std::printf("SLAM over DDS: %d frames, path %.3f m, max position error %.3f m (%.2f %%), graph %u nodes, "
              "%u edges, loops %u / rejected %u\nmedians:",
              kFrames, path_m, max_error, 100 * max_error / path_m, g.nodes._length, g.edges._length,
              g.loops_accepted, g.loops_rejected);
  for (const auto& [stage, ms] : median_ms) std::printf(" %s %.2f", stage.c_str(), ms);
  std::printf(" ms\nstatus: %s\n", status.c_str());
  EXPECT_GE(g.nodes._length, 3u) << "the excerpt produces several keyframes";
  ASSERT_GT(path_m, 2.0);
  EXPECT_LT(max_error, 0.05 * path_m + 0.05) << "pose within 5 % of the distance travelled";
  peer.pose.clear();
  }

  // Second run on the map the killed process left: it starts mid-excerpt, more than 1 m from the
  // map origin, with its own odom frame at identity. Nothing on /slam/pose until a loop to the
  // loaded nodes relocalises the new session, then poses in the old map frame.
  // The killed process's DDS entities may linger until their lease ends: wait for the new
  // process's own status instead of a matched reader.
  peer.stats.clear_status();
  Child second = spawn({kestrel_bin(), "launch", dir + "/slam.yaml"}, dir + "/launch2.log");
  ASSERT_TRUE(eventually([&] { return !peer.stats.status().empty(); }, 60)) << read_file(second.log_path);
  ASSERT_TRUE(peer.frames.wait_for_remote_subscribers(1, 60)) << read_file(second.log_path);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const int64_t offset_ns = 100'000'000'000LL;
  constexpr int kRestart = kFrames / 3;
  ASSERT_GT((truth[kRestart].translation() - truth.front().translation()).norm(), 1.0) << "not a non-origin start";
  int relocalised_at = -1;
  for (int k = kRestart; k < kFrames && relocalised_at < 0; ++k) {
    const sim::StereoFrame& pair = excerpt.frames[k];
    peer.frames.publish(stereo_frame(pair.left, pair.right, excerpt.calib, stamps[k] + offset_ns, k));
    if (eventually([&] { return peer.has_pose(stamps[k] + offset_ns); }, 0.5)) relocalised_at = k;
  }
  kill(second.pid, SIGINT);
  EXPECT_EQ(wait_exit(second, 30), 0) << read_file(second.log_path);
  ASSERT_GE(relocalised_at, 0) << "never relocalised against the loaded map\n" << read_file(second.log_path);
  const std::string log2 = read_file(second.log_path);
  EXPECT_NE(log2.find("map loaded"), std::string::npos) << log2;
  EXPECT_NE(log2.find("map saved (shutdown)"), std::string::npos) << "clean stop saves\n" << log2;
  std::lock_guard<std::mutex> lock(peer.mutex);
  const Eigen::Vector3d expected = (truth.front().inverse() * truth[relocalised_at]).translation();
  const double reloc_error = (peer.pose[stamps[relocalised_at] + offset_ns].translation() - expected).norm();
  std::printf("relocalised at frame %d, position error %.3f m\n", relocalised_at, reloc_error);
  EXPECT_LT(reloc_error, 0.2);
}

TEST(GraphSlamComponent, BadParametersAreRejectedNamingTheKey) {
  const std::string dir = test_dir("slam-it");
  const std::vector<std::pair<std::string, std::string>> cases = {{"loop_threshold: 2", "loop_threshold"},
                                                                  {"save_map: true", "save_map"},
                                                                  {"qos: map", "qos"},
                                                                  {"min_inlier: 5", "min_inlier"}};
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string path = dir + "/bad" + std::to_string(i) + ".yaml";
    write_file(path, "processes:\n  - name: slam\n    components:\n      - type: graph_slam\n"
                     "        parameters: {" + cases[i].first + "}\n");
    std::string out;
    EXPECT_EQ(run({kestrel_bin(), "launch", path}, &out, 60), 3) << cases[i].first << "\n" << out;
    EXPECT_NE(out.find(cases[i].second), std::string::npos) << out;
  }
}

}  // namespace
}  // namespace kestrel::test
