// stereo_odometry end to end: a real `kestrel launch` child runs the component; this process
// plays the camera (frames rendered from experiment1's trajectory, published in lockstep: the
// next frame only after the /odom of the previous one) and checks /odom and /tf: one per frame
// with the identical stamp, finite covariance, and the end point against the rendered ground
// truth. A corrupt frame in the middle must be dropped and reported, not crash the process.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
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
using Odometry = nav_msgs_msg_dds__Odometry_;
using Tf = tf2_msgs_msg_dds__TFMessage_;

struct Peer {
  rt::Context context;
  rt::Strand strand{"vo-test", context.participant()};
  std::mutex mutex;
  std::map<int64_t, rt::MessagePtr<Odometry>> odom;
  std::map<int64_t, double> odom_arrival_s;
  std::map<int64_t, rt::MessagePtr<Tf>> tf;
  size_t odom_count = 0;
  rt::Publisher<Frame> frames{context, "rt/stereo/frame", rt::Qos::state()};
  StatsWatcher stats{context, &strand, "stereo_odometry"};
  std::unique_ptr<rt::Subscription<Odometry>> odom_sub;
  std::unique_ptr<rt::Subscription<Tf>> tf_sub;

  Peer() {
    odom_sub = std::make_unique<rt::Subscription<Odometry>>(
        context, "rt/odom", rt::Qos::state(), &strand, [this](const rt::MessagePtr<Odometry>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          odom[rt::to_ns(m->header.stamp)] = m;
          odom_arrival_s[rt::to_ns(m->header.stamp)] = static_cast<double>(rt::Clock::monotonic_ns()) * 1e-9;
          ++odom_count;
        });
    tf_sub = std::make_unique<rt::Subscription<Tf>>(context, "rt/tf", rt::Qos::state(), &strand,
                                                    [this](const rt::MessagePtr<Tf>& m) {
                                                      std::lock_guard<std::mutex> lock(mutex);
                                                      if (m->transforms._length == 1)
                                                        tf[rt::to_ns(m->transforms._buffer[0].header.stamp)] = m;
                                                    });
  }
  ~Peer() {
    tf_sub.reset();
    odom_sub.reset();
    strand.stop();
  }
  bool has_odom(int64_t stamp) {
    std::lock_guard<std::mutex> lock(mutex);
    return odom.count(stamp) > 0;
  }
};

// Starts `kestrel launch` with one stereo_odometry component and waits until `peer` is
// connected both ways: the frame reader matched, and our /odom reader matched the component's
// writer (volatile topics do not replay) - its stats arriving shows discovery has completed.
void launch_vo(const std::string& dir, const std::string& parameters, Peer& peer, Child* launcher) {
  write_file(dir + "/vo.yaml", "processes:\n  - name: vo\n    components:\n      - type: stereo_odometry\n"
                               "        name: vo\n        parameters: {" + parameters + "}\n");
  *launcher = spawn({kestrel_bin(), "launch", dir + "/vo.yaml"}, dir + "/launch.log");
  ASSERT_TRUE(peer.frames.wait_for_remote_subscribers(1, 60)) << read_file(launcher->log_path);
  ASSERT_TRUE(eventually([&] { return !peer.stats.status().empty(); }, 30)) << read_file(launcher->log_path);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
}

TEST(StereoOdometryComponent, TracksARenderedSequenceOverDdsAndSurvivesACorruptFrame) {
  const std::string dir = test_dir("vo-it");
  constexpr int kFrames = 30;
  const int64_t epoch_ns = 1'000'000'000'000LL;
  // 3 s into the trajectory: already moving.
  const RenderedExcerpt excerpt = render_excerpt("experiment1", kFrames, /*start_s=*/3.0, /*rate_hz=*/10.0);
  const std::vector<Eigen::Isometry3d>& truth = excerpt.truth;

  Peer peer;
  Child launcher;
  ASSERT_NO_FATAL_FAILURE(launch_vo(dir, "qos: state, odom_frame: odom, base_frame: base_link", peer, &launcher));

  std::vector<int64_t> stamps;
  for (double t : excerpt.t) stamps.push_back(epoch_ns + static_cast<int64_t>(std::llround(t * 1e9)));
  std::vector<double> published_s;
  ASSERT_NO_FATAL_FAILURE(play_lockstep(
      peer.frames, excerpt, stamps, kFrames / 2, [&](int64_t stamp) { return peer.has_odom(stamp); }, peer.stats,
      launcher.log_path, &published_s));
  std::vector<double> latency_ms;
  {
    std::lock_guard<std::mutex> lock(peer.mutex);
    for (int k = 0; k < kFrames; ++k) latency_ms.push_back((peer.odom_arrival_s[stamps[k]] - published_s[k]) * 1e3);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // one more stats period
  const std::string status = peer.stats.status();
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << "the process survived the corrupt frame and stops cleanly\n"
                                        << read_file(launcher.log_path);
  const std::string log = read_file(launcher.log_path);
  EXPECT_NE(log.find("dropped frame 1000"), std::string::npos) << log;
  EXPECT_NE(status.find("frames 30"), std::string::npos) << status;
  EXPECT_NE(status.find("dropped 1"), std::string::npos) << status;

  peer.strand.drain();
  std::lock_guard<std::mutex> lock(peer.mutex);
  EXPECT_EQ(peer.odom_count, static_cast<size_t>(kFrames)) << "exactly one /odom per good frame, none for the bad";
  for (int k = 0; k < kFrames; ++k) {
    SCOPED_TRACE("frame " + std::to_string(k));
    const auto it = peer.odom.find(stamps[k]);
    ASSERT_NE(it, peer.odom.end());
    const Odometry& o = *it->second;
    EXPECT_EQ(rt::to_ns(o.header.stamp), stamps[k]);
    EXPECT_STREQ(o.header.frame_id, "odom");
    EXPECT_STREQ(o.child_frame_id, "base_link");
    for (int i = 0; i < 36; ++i) {
      ASSERT_TRUE(std::isfinite(o.pose.covariance[i]));
      ASSERT_TRUE(std::isfinite(o.twist.covariance[i]));
    }
    for (int i = 0; i < 6; ++i) EXPECT_GE(o.twist.covariance[i * 7], 0.0);
    if (k > 0) {
      for (int i = 0; i < 6; ++i) EXPECT_GT(o.pose.covariance[i * 7], 0.0) << "accumulated pose variance";
    }
    const auto tf = peer.tf.find(stamps[k]);
    ASSERT_NE(tf, peer.tf.end()) << "/tf with the same stamp";
    EXPECT_STREQ(tf->second->transforms._buffer[0].header.frame_id, "odom");
    EXPECT_STREQ(tf->second->transforms._buffer[0].child_frame_id, "base_link");
    const Eigen::Isometry3d T_tf = rt::to_isometry(tf->second->transforms._buffer[0].transform, "tf");
    EXPECT_LT((T_tf.translation() - rt::to_isometry(o.pose.pose, "odom").translation()).norm(), 1e-9);
  }

  // odom = the base pose at the first frame (initial_pose identity).
  double path_m = 0;
  for (int k = 1; k < kFrames; ++k) path_m += (truth[k].translation() - truth[k - 1].translation()).norm();
  const Eigen::Vector3d expected = (truth.front().inverse() * truth.back()).translation();
  const Eigen::Vector3d got = rt::to_isometry(peer.odom[stamps.back()]->pose.pose, "odom").translation();
  const double error = (got - expected).norm();
  std::sort(latency_ms.begin(), latency_ms.end());
  std::printf("VO over DDS: path %.3f m, expected (%.3f %.3f %.3f), got (%.3f %.3f %.3f), error %.3f m = %.2f %%\n",
              path_m, expected.x(), expected.y(), expected.z(), got.x(), got.y(), got.z(), error,
              100 * error / path_m);
  std::printf("frame -> /odom round trip: median %.1f ms, max %.1f ms; component medians:", latency_ms[kFrames / 2],
              latency_ms.back());
  for (const auto& [stage, ms] : peer.stats.median_ms()) std::printf(" %s %.2f", stage.c_str(), ms);
  std::printf(" ms\nstatus: %s\n", status.c_str());
  ASSERT_GT(path_m, 1.0) << "the excerpt must move";
  EXPECT_LT(error / path_m, 0.05) << "end point within 5 % of the distance travelled";
}

// Raw (unrectified) frames go through the Rectifier; switching the CameraInfos mid-stream
// rebuilds the VO and the pose continues. The raw model here has no distortion and R = I, so the
// rectified images equal the rendered ones and the motion inside the raw part must be right.
TEST(StereoOdometryComponent, RectifiesRawFramesAndRebuildsOnACalibrationChange) {
  const std::string dir = test_dir("vo-it");
  constexpr int kFrames = 12, kSwitch = 4;
  constexpr double kRate = 10.0, kStart = 6.0;
  const sim::World world = sim::World::load(sim::resolve_world_path("experiment1"));
  const sim::ScriptedTrajectory trajectory(world.trajectory());
  const StereoCalibration rectified = sim::default_sim_calibration(320, 240);
  StereoCalibration raw = rectified;
  raw.rectified = false;
  raw.has_raw = true;
  raw.left.K = {raw.fx, 0, raw.cx, 0, raw.fy, raw.cy, 0, 0, 1};
  raw.right.K = raw.left.K;
  raw.left.D = raw.right.D = {0, 0, 0, 0, 0};
  raw.fill_rectified_projections();
  sim::RenderOptions render_options;
  render_options.threads = 1;
  sim::StereoRenderer renderer(world, rectified, render_options);

  Peer peer;
  Child launcher;
  ASSERT_NO_FATAL_FAILURE(launch_vo(dir, "qos: state", peer, &launcher));
  std::vector<int64_t> stamps;
  std::vector<Eigen::Isometry3d> truth;
  for (int k = 0; k < kFrames; ++k) {
    const double t = kStart + k / kRate;
    truth.push_back(trajectory.pose(t));
    const sim::StereoFrame r = renderer.render(truth.back(), t);
    const int64_t stamp = static_cast<int64_t>(std::llround(t * 1e9));
    stamps.push_back(stamp);
    auto f = stereo_frame(r.left, r.right, k < kSwitch ? rectified : raw, stamp, k);
    f->rectified = k < kSwitch;
    peer.frames.publish(f);
    ASSERT_TRUE(eventually([&] { return peer.has_odom(stamp); }, 30))
        << "no /odom for frame " << k << "\n" << read_file(launcher.log_path);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const std::string status = peer.stats.status();
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
  const std::string log = read_file(launcher.log_path);
  EXPECT_NE(log.find("raw input, rectifying"), std::string::npos) << log;
  EXPECT_NE(status.find("rebuilds 1"), std::string::npos) << status;
  EXPECT_NE(status.find("dropped 0"), std::string::npos) << status;
  peer.strand.drain();
  const double rectify_ms = peer.stats.median_ms()["rectify"];
  std::lock_guard<std::mutex> lock(peer.mutex);
  EXPECT_GT(rectify_ms, 0.0) << "raw frames were remapped";
  const auto pose = [&](int k) { return rt::to_isometry(peer.odom[stamps[k]]->pose.pose, "odom"); };
  EXPECT_LT((pose(kSwitch).translation() - pose(kSwitch - 1).translation()).norm(), 1e-9)
      << "the rebuilt VO continues from the last pose";
  const Eigen::Vector3d expected = (truth[kSwitch].inverse() * truth.back()).translation();
  const Eigen::Vector3d got = (pose(kSwitch).inverse() * pose(kFrames - 1)).translation();
  std::printf("raw part: expected (%.3f %.3f %.3f), got (%.3f %.3f %.3f); rectify median %.2f ms; status %s\n",
              expected.x(), expected.y(), expected.z(), got.x(), got.y(), got.z(), rectify_ms,
              status.c_str());
  ASSERT_GT(expected.norm(), 0.3);
  EXPECT_LT((got - expected).norm() / expected.norm(), 0.05);
}

TEST(StereoOdometryComponent, BadParametersAreRejectedNamingTheKey) {
  const std::string dir = test_dir("vo-it");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"features: nope", "features"},
      {"T_base_camera: [1, 0, 0, 0, 1, 0, 0, 0, 2]", "T_base_camera"},
      {"initial_pose: [0, 0]", "initial_pose"},
      {"qos: map", "qos"},
      {"min_inlier: 5", "min_inlier"}};
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string path = dir + "/bad" + std::to_string(i) + ".yaml";
    write_file(path, "processes:\n  - name: vo\n    components:\n      - type: stereo_odometry\n"
                     "        parameters: {" + cases[i].first + "}\n");
    std::string out;
    EXPECT_EQ(run({kestrel_bin(), "launch", path}, &out, 60), 3) << cases[i].first << "\n" << out;
    EXPECT_NE(out.find(cases[i].second), std::string::npos) << out;
  }
}

}  // namespace
}  // namespace kestrel::test
