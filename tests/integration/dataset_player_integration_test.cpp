// dataset_player end to end: `kestrel dataset play` in a child process publishes the EuRoC
// excerpt over DDS; this process subscribes (reliable keep-all, so nothing is dropped), checks
// every frame against the files (stamps = cam0/data.csv, 752x480 mono8, raw CameraInfo =
// sensor.yaml intrinsics) and the ground truth; then the lockstep protocol (no second frame
// before our ack carries the first frame's stamp) and a corrupted copy under on_error skip/stop.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <opencv2/core.hpp>
#include <thread>
#include <vector>

#include "kestrel/datasets/dataset.h"
#include "kestrel/rt/clock.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

namespace fs = std::filesystem;
using Frame = kestrel_msg_dds__StereoFrame_;
using Odometry = nav_msgs_msg_dds__Odometry_;

const std::string kEuroc = "../shared/data/euroc-V1_01-micro";
// The excerpt has no mav0/state_groundtruth_estimate0/data.csv; its ground truth is this TUM file.
const std::string kEurocGt = kEuroc + "/groundtruth/V1_01_easy_vicon2gt_tum.txt";

#define REQUIRE_EUROC()                                                                          \
  if (!fs::exists(kEuroc + "/mav0/cam0/data.csv")) GTEST_SKIP() << "EuRoC excerpt absent: " << kEuroc

std::vector<int64_t> csv_stamps(const std::string& path) {
  std::ifstream in(path);
  std::vector<int64_t> out;
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#') out.push_back(std::stoll(line.substr(0, line.find(','))));
  return out;
}

// Collects /stereo/frame and /dataset/ground_truth (reliable readers, keep-all frames).
struct Listener {
  rt::Context context;
  rt::Strand strand{"listener", context.participant()};
  std::mutex mutex;
  std::vector<rt::MessagePtr<Frame>> frames;
  std::vector<rt::MessagePtr<Odometry>> truth;
  std::unique_ptr<rt::Subscription<Odometry>> truth_sub;
  std::unique_ptr<rt::Subscription<Frame>> frame_sub;

  Listener() {
    truth_sub = std::make_unique<rt::Subscription<Odometry>>(
        context, "rt/dataset/ground_truth", rt::Qos::keep_all(), &strand, [this](const rt::MessagePtr<Odometry>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          truth.push_back(m);
        });
    frame_sub = std::make_unique<rt::Subscription<Frame>>(
        context, "rt/stereo/frame", rt::Qos::keep_all(), &strand, [this](const rt::MessagePtr<Frame>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          frames.push_back(m);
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
  void settle() {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    strand.drain();
  }
};

TEST(DatasetPlayer, PlaysTheEurocExcerptCompletelyWithRawCalibrationAndGroundTruth) {
  REQUIRE_EUROC();
  const std::string dir = test_dir("dsplay-it");
  Listener listener;
  Child player = spawn({kestrel_bin(), "dataset", "play", kEuroc, "--rate", "fast", "--qos", "keep_all",
                        "--wait-subscribers", "1", "--gt", kEurocGt},
                       dir + "/play.log");
  const int code = wait_exit(player, 120);
  ASSERT_EQ(code, 0) << read_file(player.log_path);
  listener.settle();
  const std::string log = read_file(player.log_path);

  const std::vector<int64_t> stamps = csv_stamps(kEuroc + "/mav0/cam0/data.csv");
  ASSERT_EQ(stamps.size(), 95u);
  cv::FileStorage fs0(kEuroc + "/mav0/cam0/sensor.yaml", cv::FileStorage::READ);
  cv::FileStorage fs1(kEuroc + "/mav0/cam1/sensor.yaml", cv::FileStorage::READ);
  std::vector<double> in0, in1, d0;
  fs0["intrinsics"] >> in0;
  fs1["intrinsics"] >> in1;
  fs0["distortion_coefficients"] >> d0;
  ASSERT_EQ(in0.size(), 4u);
  ASSERT_EQ(in1.size(), 4u);

  std::lock_guard<std::mutex> lock(listener.mutex);
  const auto& frames = listener.frames;
  ASSERT_EQ(frames.size(), 95u) << log;
  for (size_t k = 0; k < frames.size(); ++k) {
    SCOPED_TRACE("frame " + std::to_string(k));
    const Frame& f = *frames[k];
    const int64_t stamp = rt::to_ns(f.header.stamp);
    EXPECT_EQ(stamp, stamps[k]) << "stamp = cam0/data.csv timestamp";
    if (k > 0) {
      EXPECT_GT(stamp, rt::to_ns(frames[k - 1]->header.stamp));
    }
    EXPECT_EQ(f.sequence_number, k);
    EXPECT_STREQ(f.header.frame_id, "camera_left_optical_frame");
    EXPECT_FALSE(f.rectified) << "raw EuRoC images: the stereo component rectifies";
    EXPECT_NEAR(f.baseline, 0.11008, 1e-4);
    for (const auto* image : {&f.left, &f.right}) {
      EXPECT_EQ(image->width, 752u);
      EXPECT_EQ(image->height, 480u);
      EXPECT_STREQ(image->encoding, "mono8");
      EXPECT_EQ(image->data._length, 752u * 480u);
      EXPECT_EQ(rt::to_ns(image->header.stamp), stamp);
    }
    const std::pair<const sensor_msgs_msg_dds__CameraInfo_*, const std::vector<double>*> infos[] = {
        {&f.left_info, &in0}, {&f.right_info, &in1}};
    for (const auto& [info, in] : infos) {
      EXPECT_EQ(info->width, 752u);
      EXPECT_EQ(info->height, 480u);
      EXPECT_EQ(rt::to_ns(info->header.stamp), stamp);
      EXPECT_DOUBLE_EQ(info->k[0], (*in)[0]);
      EXPECT_DOUBLE_EQ(info->k[4], (*in)[1]);
      EXPECT_DOUBLE_EQ(info->k[2], (*in)[2]);
      EXPECT_DOUBLE_EQ(info->k[5], (*in)[3]);
      EXPECT_STREQ(info->distortion_model, "plumb_bob");
    }
    ASSERT_EQ(f.left_info.d._length, d0.size());
    for (size_t i = 0; i < d0.size(); ++i) EXPECT_DOUBLE_EQ(f.left_info.d._buffer[i], d0[i]);
    const auto calib = rt::calibration_from_frame(f, "test");
    EXPECT_FALSE(calib.rectified);
  }
  // First frame's pixels equal the PNG the reader decodes.
  datasets::DatasetOptions options;
  options.ground_truth_path = kEurocGt;
  auto source = datasets::open_stereo_source(kEuroc, options);
  const auto first = source->next();
  ASSERT_TRUE(first.has_value());
  const cv::Mat wire = rt::image_view(frames[0]->left, "left");
  EXPECT_EQ(cv::norm(wire, first->left, cv::NORM_INF), 0.0);

  // Ground truth: one pose per frame at the frame stamp, map -> base_link, near the dataset's poses.
  const auto& truth = listener.truth;
  EXPECT_GE(truth.size(), 90u) << "ground truth published (volatile: a few may precede discovery)";
  const Trajectory& gt = source->ground_truth();
  ASSERT_FALSE(gt.empty());
  size_t k = 0;
  for (const auto& m : truth) {
    const int64_t stamp = rt::to_ns(m->header.stamp);
    while (k < stamps.size() && stamps[k] < stamp) ++k;
    ASSERT_LT(k, stamps.size());
    EXPECT_EQ(stamps[k], stamp) << "ground truth stamped like a frame";
    EXPECT_STREQ(m->header.frame_id, "map");
    EXPECT_STREQ(m->child_frame_id, "base_link");
    const Eigen::Isometry3d T = rt::to_isometry(m->pose.pose, "truth");
    double best = 1e9;
    for (const auto& p : gt)
      if (std::abs(p.t - stamp * 1e-9) < 0.02) best = std::min(best, (p.T_world_body.translation() - T.translation()).norm());
    EXPECT_LT(best, 0.02) << "interpolated pose lies on the ground-truth trajectory";
  }
  EXPECT_NE(log.find("published 95 frames"), std::string::npos) << log;
}

TEST(DatasetPlayer, LockstepReleasesTheNextFrameOnlyWhenTheAckCarriesTheLastStamp) {
  REQUIRE_EUROC();
  const std::string dir = test_dir("dsplay-it");
  Listener listener;
  rt::Publisher<Odometry> ack(listener.context, "rt/test/ack", rt::Qos::state());
  Child player = spawn({kestrel_bin(), "dataset", "play", kEuroc, "--rate", "lockstep", "--ack-topic", "/test/ack",
                        "--ack-timeout", "60", "--qos", "keep_all"},
                       dir + "/play.log");
  ASSERT_TRUE(eventually([&] { return listener.count() >= 1; }, 30)) << read_file(player.log_path);
  ASSERT_TRUE(ack.wait_for_remote_subscribers(1, 20)) << read_file(player.log_path);
  auto send_ack = [&](int64_t stamp) {
    auto m = rt::make_message<Odometry>();
    rt::fill_header(m->header, stamp, "odom");
    rt::set_string(m->child_frame_id, "base_link");
    m->pose.pose.orientation.w = 1.0;
    ack.publish(m);
  };
  auto stamp_of = [&](size_t i) {
    std::lock_guard<std::mutex> lock(listener.mutex);
    return rt::to_ns(listener.frames.at(i)->header.stamp);
  };
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(listener.count(), 1u) << "no second frame before the first is acknowledged";
  send_ack(stamp_of(0) + 1);  // a foreign stamp releases nothing
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  EXPECT_EQ(listener.count(), 1u) << "an ack with another stamp must not release a frame";
  for (size_t i = 0; i < 5; ++i) {
    send_ack(stamp_of(i));
    ASSERT_TRUE(eventually([&] { return listener.count() >= i + 2; }, 20)) << "frame " << i + 1;
    send_ack(stamp_of(i));  // duplicate: ignored
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_EQ(listener.count(), i + 2) << "one frame per ack";
  }
  const std::vector<int64_t> stamps = csv_stamps(kEuroc + "/mav0/cam0/data.csv");
  EXPECT_EQ(stamp_of(5), stamps[5]);
  // Now a consumer that acknowledges at once: the rest arrives in order, one per ack, and the
  // player exits at the end. Prints the lockstep round-trip rate (informative, not asserted).
  const auto t0 = std::chrono::steady_clock::now();
  size_t acked = 5;
  const auto deadline = t0 + std::chrono::seconds(120);
  while (listener.count() < stamps.size() && std::chrono::steady_clock::now() < deadline) {
    const size_t n = listener.count();
    if (n > acked) {
      ASSERT_EQ(n, acked + 1) << "never more than one unacknowledged frame";
      send_ack(stamp_of(acked));
      ++acked;
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(listener.count(), stamps.size()) << read_file(player.log_path);
  send_ack(stamp_of(stamps.size() - 1));
  for (size_t i = 0; i < stamps.size(); ++i) EXPECT_EQ(stamp_of(i), stamps[i]) << "frame " << i;
  std::printf("lockstep over DDS: %zu frames in %.2f s = %.1f frames/s (ack round trip included)\n",
              stamps.size() - 6, seconds, static_cast<double>(stamps.size() - 6) / seconds);
  EXPECT_EQ(wait_exit(player, 30), 0) << read_file(player.log_path);
  EXPECT_NE(read_file(player.log_path).find("ack timeouts 0"), std::string::npos) << read_file(player.log_path);
}

// The first `frames` pairs (images, data.csv rows, sensor.yaml) of the excerpt, no ground truth.
void copy_subset(const std::string& dst, size_t frames) {
  for (const char* cam : {"cam0", "cam1"}) {
    const fs::path src = fs::path(kEuroc) / "mav0" / cam, out = fs::path(dst) / "mav0" / cam;
    fs::create_directories(out / "data");
    fs::copy_file(src / "sensor.yaml", out / "sensor.yaml");
    std::ifstream in(src / "data.csv");
    std::ofstream csv(out / "data.csv");
    std::string line;
    size_t n = 0;
    while (std::getline(in, line) && n < frames) {
      csv << line << '\n';
      if (line.empty() || line[0] == '#') continue;
      fs::copy_file(src / "data" / line.substr(line.find(',') + 1), out / "data" / line.substr(line.find(',') + 1));
      ++n;
    }
  }
}

TEST(DatasetPlayer, CorruptedFrameIsSkippedAndReportedOrStopsWithExitCode3) {
  REQUIRE_EUROC();
  const std::string dir = test_dir("dsplay-it");
  const std::string data = dir + "/euroc10";
  copy_subset(data, 10);
  const std::vector<int64_t> stamps = csv_stamps(data + "/mav0/cam0/data.csv");
  ASSERT_EQ(stamps.size(), 10u);
  const std::string bad = data + "/mav0/cam0/data/" + std::to_string(stamps[4]) + ".png";
  fs::resize_file(bad, 200);  // truncated PNG
  {
    Listener listener;
    std::string out;
    const int code = run({kestrel_bin(), "dataset", "play", data, "--rate", "fast", "--on-error", "skip", "--qos",
                          "keep_all", "--wait-subscribers", "1", "--json"},
                         &out, 60);
    listener.settle();
    EXPECT_EQ(code, 0) << out;
    EXPECT_NE(out.find("\"published\": 9"), std::string::npos) << out;
    EXPECT_NE(out.find("\"skipped\": 1"), std::string::npos) << out;
    EXPECT_NE(out.find("\"problems\": 1"), std::string::npos) << out;
    EXPECT_NE(out.find(std::to_string(stamps[4]) + ".png"), std::string::npos) << "the log names the bad file\n" << out;
    std::lock_guard<std::mutex> lock(listener.mutex);
    ASSERT_EQ(listener.frames.size(), 9u) << out;
    for (size_t k = 0; k < 9; ++k) EXPECT_EQ(rt::to_ns(listener.frames[k]->header.stamp), stamps[k < 4 ? k : k + 1]);
    EXPECT_TRUE(listener.truth.empty()) << "the copy has no ground truth";
  }
  {
    Listener listener;
    std::string out;
    const int code = run({kestrel_bin(), "dataset", "play", data, "--rate", "fast", "--on-error", "stop", "--qos",
                          "keep_all", "--wait-subscribers", "1"},
                         &out, 60);
    listener.settle();
    EXPECT_EQ(code, 3) << out;
    EXPECT_NE(out.find("error: "), std::string::npos) << out;
    EXPECT_EQ(listener.count(), 4u) << "every frame before the bad one is delivered\n" << out;
  }
  std::string out;
  EXPECT_EQ(run({kestrel_bin(), "dataset", "play", dir + "/no_such_dataset", "--rate", "fast"}, &out, 30), 3) << out;
}

}  // namespace
}  // namespace kestrel::test
