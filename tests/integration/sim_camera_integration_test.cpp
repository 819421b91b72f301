// sim_camera end to end: a real `kestrel launch` child renders and publishes over DDS; this
// process subscribes, checks the stream (rate, stamps, sequence, calibration, ground truth) and
// re-renders frames locally to prove the bytes are deterministic across the wire. Then the
// lockstep protocol: no next frame without an ack carrying the last stamp.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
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
#include "process_util.h"

namespace kestrel::test {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using Odometry = nav_msgs_msg_dds__Odometry_;

std::string camera_yaml(const std::string& parameters) {
  return "processes:\n  - name: camera\n    components:\n      - type: sim_camera\n        name: cam\n"
         "        parameters: {" + parameters + "}\n";
}

// Collects what arrives on /stereo/frame and /sim/ground_truth (reliable readers).
struct Listener {
  rt::Context context;
  rt::Strand strand{"listener", context.participant()};
  std::mutex mutex;
  std::vector<rt::MessagePtr<Frame>> frames;
  std::vector<double> arrival_s;
  std::map<int64_t, rt::MessagePtr<Odometry>> truth;
  std::unique_ptr<rt::Subscription<Odometry>> truth_sub;
  std::unique_ptr<rt::Subscription<Frame>> frame_sub;

  Listener() {
    truth_sub = std::make_unique<rt::Subscription<Odometry>>(
        context, "rt/sim/ground_truth", rt::Qos::state(), &strand, [this](const rt::MessagePtr<Odometry>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          truth[rt::to_ns(m->header.stamp)] = m;
        });
    frame_sub = std::make_unique<rt::Subscription<Frame>>(
        context, "rt/stereo/frame", rt::Qos::state(), &strand, [this](const rt::MessagePtr<Frame>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          frames.push_back(m);
          arrival_s.push_back(static_cast<double>(rt::Clock::monotonic_ns()) * 1e-9);
        });
  }
  ~Listener() {
    frame_sub.reset();
    truth_sub.reset();
    strand.stop();
  }
  size_t count() {
    std::lock_guard<std::mutex> lock(mutex);
    return frames.size();
  }
};

std::vector<uint8_t> bytes(const sensor_msgs_msg_dds__Image_& image) {
  return std::vector<uint8_t>(image.data._buffer, image.data._buffer + image.data._length);
}

TEST(SimCamera, StreamsConsistentFramesThatMatchALocalRender) {
  const std::string dir = test_dir("sim-it");
  // 160x120, 10 Hz, 2 s of experiment1's trajectory = 21 frames; reliable so none is lost.
  write_file(dir + "/cam.yaml",
             camera_yaml("world: experiment1, width: 160, height: 120, rate_hz: 10, duration_s: 2.0, "
                         "noise_sigma: 2.0, seed: 7, epoch_s: 100, qos: state, wait_for_subscribers: 1, "
                         "exit_at_end: true"));
  Listener listener;
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/cam.yaml"}, dir + "/launch.log");
  const int code = wait_exit(launcher, 90);
  ASSERT_EQ(code, 0) << read_file(launcher.log_path);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  listener.strand.drain();

  std::lock_guard<std::mutex> lock(listener.mutex);
  const auto& frames = listener.frames;
  ASSERT_EQ(frames.size(), 21u) << read_file(launcher.log_path);
  const double span = listener.arrival_s.back() - listener.arrival_s.front();
  const double rate = static_cast<double>(frames.size() - 1) / span;
  EXPECT_GT(rate, 4.0) << "frames should arrive at about 10 Hz";
  EXPECT_LT(rate, 25.0) << "frames should arrive at about 10 Hz";

  const sim::World world = sim::World::load(sim::resolve_world_path("experiment1"));
  const sim::ScriptedTrajectory trajectory(world.trajectory());
  StereoCalibration calib = sim::default_sim_calibration(160, 120);
  sim::RenderOptions options;
  options.noise_sigma = 2.0;
  options.noise_seed = 7;
  sim::StereoRenderer renderer(world, calib, options);
  const int64_t epoch_ns = 100'000'000'000LL;

  size_t with_truth = 0;
  for (size_t k = 0; k < frames.size(); ++k) {
    const Frame& f = *frames[k];
    const int64_t stamp = rt::to_ns(f.header.stamp);
    SCOPED_TRACE("frame " + std::to_string(k));
    EXPECT_EQ(f.sequence_number, k);
    EXPECT_EQ(stamp, epoch_ns + static_cast<int64_t>(k) * 100'000'000LL) << "sim time = epoch + k / rate";
    if (k > 0) {
      EXPECT_GT(stamp, rt::to_ns(frames[k - 1]->header.stamp));
    }
    EXPECT_STREQ(f.header.frame_id, "camera_left_optical_frame");
    EXPECT_TRUE(f.rectified);
    EXPECT_DOUBLE_EQ(f.baseline, 0.23);
    for (const auto* image : {&f.left, &f.right}) {
      EXPECT_EQ(image->width, 160u);
      EXPECT_EQ(image->height, 120u);
      EXPECT_EQ(image->step, 160u);
      EXPECT_STREQ(image->encoding, "mono8");
      EXPECT_EQ(image->data._length, 160u * 120u);
      EXPECT_EQ(rt::to_ns(image->header.stamp), stamp);
    }
    for (const auto* info : {&f.left_info, &f.right_info}) {
      EXPECT_EQ(info->width, 160u);
      EXPECT_EQ(info->height, 120u);
      EXPECT_EQ(rt::to_ns(info->header.stamp), stamp);
      EXPECT_DOUBLE_EQ(info->p[0], calib.fx);
      EXPECT_DOUBLE_EQ(info->p[5], calib.fy);
      EXPECT_DOUBLE_EQ(info->p[2], calib.cx);
      EXPECT_DOUBLE_EQ(info->p[6], calib.cy);
      EXPECT_DOUBLE_EQ(info->p[10], 1.0);
    }
    EXPECT_DOUBLE_EQ(f.left_info.p[3], 0.0);
    EXPECT_NEAR(f.right_info.p[3], -calib.fx * 0.23, 1e-12) << "right Tx = -fx * B";
    const StereoCalibration decoded = rt::calibration_from_frame(f, "test");
    EXPECT_NEAR(decoded.baseline_m, 0.23, 1e-12);

    const double t = static_cast<double>(stamp - epoch_ns) * 1e-9;
    const Eigen::Isometry3d T = trajectory.pose(t);
    const auto it = listener.truth.find(stamp);
    if (it != listener.truth.end()) {
      ++with_truth;
      const Odometry& gt = *it->second;
      EXPECT_STREQ(gt.header.frame_id, "map");
      EXPECT_STREQ(gt.child_frame_id, "base_link");
      const Eigen::Isometry3d T_gt = rt::to_isometry(gt.pose.pose, "gt");
      EXPECT_LT((T_gt.translation() - T.translation()).norm(), 1e-9);
      EXPECT_LT((T_gt.linear() - T.linear()).norm(), 1e-9);
      const Eigen::Vector3d v_map = T.linear() * Eigen::Vector3d(gt.twist.twist.linear.x, gt.twist.twist.linear.y,
                                                                 gt.twist.twist.linear.z);
      EXPECT_LT((v_map - trajectory.velocity(t)).norm(), 1e-9);
    }
    if (k % 5 == 0) {  // byte-exact against a local render of the same world, pose, time and options
      const sim::StereoFrame local = renderer.render(T, t);
      ASSERT_TRUE(local.left.isContinuous() && local.right.isContinuous());
      EXPECT_TRUE(bytes(f.left) == std::vector<uint8_t>(local.left.data, local.left.data + local.left.total()))
          << "left image differs from the local render";
      EXPECT_TRUE(bytes(f.right) == std::vector<uint8_t>(local.right.data, local.right.data + local.right.total()))
          << "right image differs from the local render";
    }
  }
  // Ground truth is reliable too, but its reader may match a moment after the frame reader.
  EXPECT_GE(with_truth, frames.size() - 2);
  EXPECT_TRUE(listener.truth.count(rt::to_ns(frames.back()->header.stamp)));
}

TEST(SimCamera, LockstepWaitsForTheAckOfTheLastStamp) {
  const std::string dir = test_dir("sim-it");
  write_file(dir + "/cam.yaml",
             camera_yaml("world: experiment1, width: 160, height: 120, rate_hz: 10, qos: state, lockstep: true, "
                         "ack_topic: /test/ack, ack_type: odometry, ack_timeout_s: 60, exit_at_end: false"));
  Listener listener;
  rt::Publisher<Odometry> ack(listener.context, "rt/test/ack", rt::Qos::state());
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/cam.yaml"}, dir + "/launch.log");
  ASSERT_TRUE(eventually([&] { return listener.count() >= 1; }, 60)) << read_file(launcher.log_path);
  ASSERT_TRUE(ack.wait_for_remote_subscribers(1, 30)) << "the camera's ack reader never matched";

  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  EXPECT_EQ(listener.count(), 1u) << "no second frame without an ack";

  int64_t stamp0 = 0;
  {
    std::lock_guard<std::mutex> lock(listener.mutex);
    stamp0 = rt::to_ns(listener.frames[0]->header.stamp);
  }
  auto send_ack = [&](int64_t stamp_ns) {
    auto m = rt::make_message<Odometry>();
    rt::fill_header(m->header, stamp_ns, "odom");
    rt::set_string(m->child_frame_id, "base_link");
    m->pose.pose.orientation.w = 1.0;
    ack.publish(m);
  };
  send_ack(stamp0 + 12345);  // a foreign stamp is not an ack
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(listener.count(), 1u) << "an ack with another stamp must not release a frame";

  send_ack(stamp0);
  ASSERT_TRUE(eventually([&] { return listener.count() >= 2; }, 20)) << read_file(launcher.log_path);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  {
    std::lock_guard<std::mutex> lock(listener.mutex);
    ASSERT_EQ(listener.frames.size(), 2u) << "one ack releases exactly one frame";
    EXPECT_EQ(listener.frames[1]->sequence_number, 1u);
    EXPECT_EQ(rt::to_ns(listener.frames[1]->header.stamp), stamp0 + 100'000'000LL)
        << "lockstep keeps sim time at k / rate whatever the wall time";
  }
  send_ack(stamp0 + 100'000'000LL);
  ASSERT_TRUE(eventually([&] { return listener.count() >= 3; }, 20)) << read_file(launcher.log_path);

  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
}

TEST(SimCamera, LockstepTimeoutKeepsTheStreamGoing) {
  const std::string dir = test_dir("sim-it");
  write_file(dir + "/cam.yaml",
             camera_yaml("world: iron_tank, width: 96, height: 72, rate_hz: 10, qos: state, lockstep: true, "
                         "ack_topic: /planner/status, ack_timeout_s: 0.3, exit_at_end: false"));
  Listener listener;
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/cam.yaml"}, dir + "/launch.log");
  EXPECT_TRUE(eventually([&] { return listener.count() >= 3; }, 60)) << read_file(launcher.log_path);
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0);
  EXPECT_NE(read_file(launcher.log_path).find("no ack for stamp"), std::string::npos) << read_file(launcher.log_path);
}

TEST(SimCamera, VehicleModeRendersAtTheReceivedPoseWithDepth) {
  const std::string dir = test_dir("sim-it");
  write_file(dir + "/cam.yaml",
             camera_yaml("world: experiment1, mode: vehicle, width: 120, height: 90, rate_hz: 10, qos: state, "
                         "publish_depth: true, exit_at_end: false"));
  Listener listener;
  std::mutex depth_mutex;
  std::map<int64_t, rt::MessagePtr<sensor_msgs_msg_dds__Image_>> depths;
  rt::Subscription<sensor_msgs_msg_dds__Image_> depth_sub(
      listener.context, "rt/stereo/depth_gt", rt::Qos::state(), &listener.strand,
      [&](const rt::MessagePtr<sensor_msgs_msg_dds__Image_>& m) {
        std::lock_guard<std::mutex> lock(depth_mutex);
        depths[rt::to_ns(m->header.stamp)] = m;
      });
  rt::Publisher<geometry_msgs_msg_dds__PoseStamped_> vehicle(listener.context, "rt/sim/vehicle_pose",
                                                             rt::Qos::state());
  Child launcher = spawn({kestrel_bin(), "launch", dir + "/cam.yaml"}, dir + "/launch.log");
  ASSERT_TRUE(vehicle.wait_for_remote_subscribers(1, 60)) << read_file(launcher.log_path);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(listener.count(), 0u) << "nothing is rendered before the first vehicle pose";

  const Eigen::Isometry3d T_sent = sim::pose_from_xyz_ypr(Eigen::Vector3d(3.0, 2.0, 1.5), 0.4, 0.05);
  auto pose = rt::make_message<geometry_msgs_msg_dds__PoseStamped_>();
  rt::fill_header(pose->header, 0, "map");
  rt::fill_pose(pose->pose, T_sent);
  vehicle.publish(pose);
  ASSERT_TRUE(eventually([&] { return listener.count() >= 3; }, 30)) << read_file(launcher.log_path);
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
  listener.strand.drain();

  const Eigen::Isometry3d T = rt::to_isometry(pose->pose, "sent");  // what the camera decoded
  const sim::World world = sim::World::load(sim::resolve_world_path("experiment1"));
  sim::StereoRenderer renderer(world, sim::default_sim_calibration(120, 90));
  std::lock_guard<std::mutex> lock(listener.mutex);
  std::lock_guard<std::mutex> lock_depth(depth_mutex);
  const Frame& f = *listener.frames.back();
  const int64_t stamp = rt::to_ns(f.header.stamp);
  const sim::StereoFrame local = renderer.render(T, static_cast<double>(stamp) * 1e-9);
  EXPECT_TRUE(bytes(f.left) == std::vector<uint8_t>(local.left.data, local.left.data + local.left.total()));
  EXPECT_TRUE(bytes(f.right) == std::vector<uint8_t>(local.right.data, local.right.data + local.right.total()));
  const auto truth = listener.truth.find(stamp);
  ASSERT_NE(truth, listener.truth.end());
  EXPECT_LT((rt::to_isometry(truth->second->pose.pose, "gt").translation() - T_sent.translation()).norm(), 1e-12);
  const auto depth = depths.find(stamp);
  ASSERT_NE(depth, depths.end()) << "depth_gt carries the frame's stamp";
  EXPECT_STREQ(depth->second->encoding, "32FC1");
  const cv::Mat d = rt::image_view(*depth->second, "depth_gt");
  ASSERT_EQ(d.type(), CV_32FC1);
  ASSERT_EQ(d.rows, 90);
  ASSERT_EQ(d.cols, 120);
  EXPECT_EQ(std::memcmp(d.data, local.depth.data, 120 * 90 * sizeof(float)), 0) << "depth equals the local render";
}

struct BadParameter {
  const char* name;
  const char* parameters;
  const char* key;
};

class SimCameraBadParameter : public ::testing::TestWithParam<BadParameter> {};

TEST_P(SimCameraBadParameter, ExitsWithInputErrorNamingTheKey) {
  const std::string dir = test_dir("sim-it");
  const std::string path = dir + "/" + GetParam().name + ".yaml";
  write_file(path, camera_yaml(GetParam().parameters));
  std::string out;
  EXPECT_EQ(run({kestrel_bin(), "launch", path}, &out, 60), 3) << out;
  EXPECT_NE(out.find(GetParam().key), std::string::npos) << out;
}

INSTANTIATE_TEST_SUITE_P(Cases, SimCameraBadParameter,
                         ::testing::Values(BadParameter{"mode", "mode: flying", "mode"},
                                           BadParameter{"world", "world: no_such_world", "world"},
                                           BadParameter{"rate", "rate_hz: -1", "rate_hz"},
                                           BadParameter{"width", "width: 2", "width"},
                                           BadParameter{"typo", "rate: 10", "rate"}));

}  // namespace
}  // namespace kestrel::test
