// stereo_depth end to end: a real `kestrel launch` child runs the stereo_depth component; this
// process plays the camera (StereoFrames of synthetic textured fronto-parallel planes with a known
// disparity, so Z = fx * B / d is known) and checks /stereo/points, /stereo/free_rays and
// /stereo/disparity: depth, stamps, frame ids; then malformed frames, which must be dropped
// without taking the process down.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "kestrel/rt/clock.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "process_util.h"

namespace kestrel::test {
namespace {

using Frame = kestrel_msg_dds__StereoFrame_;
using Cloud = sensor_msgs_msg_dds__PointCloud2_;
using Image = sensor_msgs_msg_dds__Image_;
using Stats = kestrel_msg_dds__ComponentStats_;

constexpr double kFx = 400.0;
constexpr double kBaseline = 0.12;
constexpr int64_t kEpochNs = 1'000'000'000'000LL + 123'456'789LL;  // odd nanoseconds: exact stamp copy

std::string depth_yaml(const std::string& parameters) {
  return "processes:\n  - name: depth\n    components:\n      - type: stereo_depth\n        name: depth\n"
         "        parameters: {" + parameters + "}\n";
}

// Seeded blurred noise: texture everywhere, so every pixel has a unique match.
cv::Mat texture(int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(0, 255);
  cv::Mat t(height, width, CV_8UC1);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) t.at<uint8_t>(r, c) = static_cast<uint8_t>(u(rng));
  cv::GaussianBlur(t, t, cv::Size(3, 3), 0.8);
  return t;
}

// A fronto-parallel plane at disparity d (px): right(x) = left(x + d), i.e. x_right = x_left - d.
// Sub-pixel d uses bilinear resampling of a wider texture.
void plane_pair(int width, int height, double d, uint32_t seed, cv::Mat* left, cv::Mat* right) {
  const int margin = static_cast<int>(std::ceil(d)) + 2;
  const cv::Mat wide = texture(width + margin, height, seed);
  *left = wide(cv::Rect(0, 0, width, height)).clone();
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, d, 0, 1, 0);  // dst(x) = src(x + d)
  cv::warpAffine(wide, *right, shift, cv::Size(width, height), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
}

StereoCalibration calibration(int width, int height) {
  StereoCalibration c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = kFx;
  c.cx = (width - 1) / 2.0;
  c.cy = (height - 1) / 2.0;
  c.baseline_m = kBaseline;
  c.rectified = true;
  return c;
}

std::shared_ptr<Frame> make_frame(const cv::Mat& left, const cv::Mat& right, int64_t stamp_ns, uint64_t seq,
                                  bool rectified = true) {
  auto f = rt::make_message<Frame>();
  rt::fill_stereo_frame(*f, left, right, calibration(left.cols, left.rows), stamp_ns, seq, "camera_left_optical_frame");
  f->rectified = rectified;
  if (!rectified) {  // raw model: pinhole without distortion, identity rectification
    for (auto* info : {&f->left_info, &f->right_info}) {
      const double d[5] = {0, 0, 0, 0, 0};
      rt::assign_sequence(info->d, d, 5);
    }
  }
  return f;
}

// The camera side of the test: publishes frames, collects the component's outputs by stamp.
struct Camera {
  rt::Context context;
  rt::Strand strand{"camera", context.participant()};
  rt::Publisher<Frame> frames{context, "rt/stereo/frame", rt::Qos::keep_all()};
  std::mutex mutex;
  std::map<int64_t, rt::MessagePtr<Cloud>> points, rays;
  std::map<int64_t, rt::MessagePtr<Image>> disparities;
  std::map<int64_t, double> arrival_s;
  rt::MessagePtr<Stats> last_stats;
  std::unique_ptr<rt::Subscription<Cloud>> points_sub, rays_sub;
  std::unique_ptr<rt::Subscription<Image>> disparity_sub;
  std::unique_ptr<rt::Subscription<Stats>> stats_sub;

  explicit Camera(rt::ContextOptions options = {}) : context(std::move(options)) {
    points_sub = std::make_unique<rt::Subscription<Cloud>>(
        context, "rt/stereo/points", rt::Qos::keep_all(), &strand, [this](const rt::MessagePtr<Cloud>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          points[rt::to_ns(m->header.stamp)] = m;
          arrival_s[rt::to_ns(m->header.stamp)] = static_cast<double>(rt::Clock::monotonic_ns()) * 1e-9;
        });
    rays_sub = std::make_unique<rt::Subscription<Cloud>>(
        context, "rt/stereo/free_rays", rt::Qos::keep_all(), &strand, [this](const rt::MessagePtr<Cloud>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          rays[rt::to_ns(m->header.stamp)] = m;
        });
    disparity_sub = std::make_unique<rt::Subscription<Image>>(
        context, "rt/stereo/disparity", rt::Qos::keep_all(), &strand, [this](const rt::MessagePtr<Image>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          disparities[rt::to_ns(m->header.stamp)] = m;
        });
    stats_sub = std::make_unique<rt::Subscription<Stats>>(
        context, "rt/kestrel/stats", rt::Qos::keep_all(), &strand, [this](const rt::MessagePtr<Stats>& m) {
          std::lock_guard<std::mutex> lock(mutex);
          if (rt::get_string(m->type) == "stereo_depth") last_stats = m;
        });
  }
  ~Camera() {
    stats_sub.reset();
    disparity_sub.reset();
    rays_sub.reset();
    points_sub.reset();
    strand.stop();
  }
  rt::MessagePtr<Cloud> cloud_at(int64_t stamp) {
    std::lock_guard<std::mutex> lock(mutex);
    const auto it = points.find(stamp);
    return it == points.end() ? nullptr : it->second;
  }
  size_t cloud_count() {
    std::lock_guard<std::mutex> lock(mutex);
    return points.size();
  }
  // Publishes and waits for the cloud with this stamp (lockstep); republishes every `retry_s`
  // (the first frames may go out while the component's writers are still matching our readers).
  rt::MessagePtr<Cloud> process(const std::shared_ptr<Frame>& frame, double timeout_s, double retry_s = 1e9) {
    const int64_t stamp = rt::to_ns(frame->header.stamp);
    const auto t0 = std::chrono::steady_clock::now();
    auto last_send = t0;
    frames.publish(frame);
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < timeout_s) {
      if (auto c = cloud_at(stamp)) return c;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - last_send).count() > retry_s) {
        frames.publish(frame);
        last_send = std::chrono::steady_clock::now();
      }
    }
    return nullptr;
  }
};

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// `kestrel launch` of one stereo_depth component with these parameters (YAML flow-map body).
Child launch_depth(const std::string& parameters) {
  const std::string dir = test_dir("stereo-it");
  write_file(dir + "/depth.yaml", depth_yaml(parameters));
  return spawn({kestrel_bin(), "launch", dir + "/depth.yaml"}, dir + "/launch.log");
}

bool alive(pid_t pid) { return kill(pid, 0) == 0; }

size_t count_of(const std::string& text, const std::string& needle) {
  size_t n = 0;
  for (size_t p = text.find(needle); p != std::string::npos; p = text.find(needle, p + 1)) ++n;
  return n;
}

void expect_plane(const Cloud& cloud, double d_px, size_t min_points) {
  const double z_true = kFx * kBaseline / d_px;
  const std::vector<Eigen::Vector3f> pts = rt::cloud_xyz(cloud, "stereo/points");
  ASSERT_GE(pts.size(), min_points);
  std::vector<double> z;
  z.reserve(pts.size());
  for (const auto& p : pts) z.push_back(p.z());
  const double z_med = median(z);
  EXPECT_LT(std::fabs(z_med - z_true) / z_true, 0.01) << "median depth " << z_med << " m, true " << z_true << " m";
  EXPECT_STREQ(cloud.header.frame_id, "camera_left_optical_frame");
  EXPECT_EQ(cloud.point_step, 12u);
  EXPECT_EQ(cloud.height, 1u);
}

TEST(StereoDepthComponent, PlanesGiveTheirDepthWithTheFrameStampAndBadFramesAreDropped) {
  Camera camera;
  Child launcher = launch_depth("qos: keep_all, max_disparity: 64, publish_disparity: true");
  ASSERT_TRUE(camera.frames.wait_for_remote_subscribers(1, 60)) << read_file(launcher.log_path);

  const int w = 320, h = 240;
  uint64_t seq = 0;
  auto stamp_of = [](uint64_t k) { return kEpochNs + static_cast<int64_t>(k) * 100'000'000LL; };
  struct Case {
    double d;
    bool rectified;
  };
  // Integer and sub-pixel disparities, rectified and raw (identity rectification) input; the
  // raw frame also changes the camera infos, so the component must rebuild its StereoDepth.
  const std::vector<Case> cases = {{16.0, true}, {10.5, true}, {24.0, false}, {16.0, true}};
  for (const Case& c : cases) {
    SCOPED_TRACE("d " + std::to_string(c.d) + (c.rectified ? " rectified" : " raw"));
    cv::Mat left, right;
    plane_pair(w, h, c.d, static_cast<uint32_t>(seq + 1), &left, &right);
    const int64_t stamp = stamp_of(seq);
    const auto cloud = camera.process(make_frame(left, right, stamp, seq, c.rectified), 60, seq == 0 ? 2.0 : 1e9);
    ++seq;
    ASSERT_TRUE(cloud) << "no cloud for the frame\n" << read_file(launcher.log_path);
    EXPECT_EQ(rt::to_ns(cloud->header.stamp), stamp);
    expect_plane(*cloud, c.d, static_cast<size_t>(w * h / 2));
  }
  // Free rays and disparity carry the same stamps (published before the points).
  {
    std::lock_guard<std::mutex> lock(camera.mutex);
    for (const auto& [stamp, cloud] : camera.points) {
      ASSERT_TRUE(camera.rays.count(stamp)) << "free rays missing for stamp " << stamp;
      const auto& rays = *camera.rays.at(stamp);
      EXPECT_EQ(rt::to_ns(rays.header.stamp), stamp);
      EXPECT_STREQ(rays.header.frame_id, "camera_left_optical_frame");
      ASSERT_TRUE(camera.disparities.count(stamp));
      const Image& disp = *camera.disparities.at(stamp);
      EXPECT_STREQ(disp.encoding, "32FC1");
      EXPECT_EQ(disp.width, static_cast<uint32_t>(w));
      EXPECT_EQ(disp.height, static_cast<uint32_t>(h));
      // The image border yields free rays as free-space end points: without a match, bounded by the
      // plane matched right of the border (never through it; the farthest plane is d = 10.5), or at a
      // (mis)match beyond the 7 m stereo range.
      for (const auto& r : rt::cloud_xyz(rays, "free_rays")) {
        EXPECT_GT(r.z(), 0.0f);
        EXPECT_TRUE(r.z() < kFx * kBaseline / 10.5 || r.z() > 7.0f) << r.transpose();
      }
    }
    const Image& disp = *camera.disparities.at(stamp_of(0));
    const cv::Mat dm = rt::image_view(disp, "disparity");
    std::vector<double> valid;
    for (int r = 0; r < dm.rows; ++r)
      for (int col = 0; col < dm.cols; ++col)
        if (std::isfinite(dm.at<float>(r, col))) valid.push_back(dm.at<float>(r, col));
    EXPECT_NEAR(median(valid), 16.0, 0.1);
  }

  // Malformed frames: each is sent twice (logged once), none produces a cloud, the process lives.
  cv::Mat left, right;
  plane_pair(w, h, 16.0, 99, &left, &right);
  std::vector<std::shared_ptr<Frame>> bad;
  {
    auto f = make_frame(left, right, stamp_of(seq), seq);  // data shorter than step * height
    rt::resize_sequence(f->left.data, static_cast<size_t>(w) * h / 2);
    bad.push_back(f);
    ++seq;
  }
  {
    auto f = make_frame(left, right, stamp_of(seq), seq);  // unknown encoding
    rt::set_string(f->right.encoding, "yuv422_weird");
    bad.push_back(f);
    ++seq;
  }
  {
    auto f = make_frame(left, right, stamp_of(seq), seq);  // 32FC1 is no camera image
    cv::Mat fl;
    left.convertTo(fl, CV_32F);
    rt::fill_image(f->left, fl, stamp_of(seq), "camera_left_optical_frame");
    bad.push_back(f);
    ++seq;
  }
  {
    auto f = make_frame(left, right(cv::Rect(0, 0, w - 16, h)).clone(), stamp_of(seq), seq);  // size mismatch
    bad.push_back(f);
    ++seq;
  }
  {
    auto f = make_frame(left, right, stamp_of(seq), seq);  // NaN calibration
    f->left_info.p[0] = std::nan("");
    bad.push_back(f);
    ++seq;
  }
  {
    auto f = make_frame(left, right, stamp_of(seq), seq);  // infos disagree with the image size
    f->left_info.width = f->right_info.width = 640;
    bad.push_back(f);
    ++seq;
  }
  for (int repeat = 0; repeat < 2; ++repeat)
    for (const auto& f : bad) camera.frames.publish(f);
  // A good frame after them still gets its cloud (the component processes in order).
  plane_pair(w, h, 20.0, 123, &left, &right);
  const int64_t good_stamp = stamp_of(seq);
  const auto cloud = camera.process(make_frame(left, right, good_stamp, seq), 60);
  ++seq;
  ASSERT_TRUE(cloud) << read_file(launcher.log_path);
  expect_plane(*cloud, 20.0, static_cast<size_t>(w * h / 2));
  EXPECT_TRUE(alive(launcher.pid));
  for (const auto& f : bad) EXPECT_FALSE(camera.cloud_at(rt::to_ns(f->header.stamp))) << "bad frame gave a cloud";
  const std::string log = read_file(launcher.log_path);
  EXPECT_EQ(count_of(log, "unsupported image encoding 'yuv422_weird'"), 1u) << log;
  EXPECT_EQ(count_of(log, "contains NaN/inf"), 1u) << log;
  EXPECT_EQ(count_of(log, "dropping bad frame"), bad.size()) << "one line per distinct error\n" << log;

  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
}

// A rogue camera (docs/reliability.md "bad input"): this process's participant runs the shipped
// loopback config minus MaxSampleSize, the component the shipped config with max_image_width x
// max_image_height 640x480. Dropped by the component: an 800x600 frame (its camera infos agree,
// so only the limit stops it), a row step far beyond the pixels, data longer than step * height.
// Dropped by DDS before reassembly: a 2 x 18 MB frame above MaxSampleSize (32 MiB). The component
// keeps serving: the next good frame gets its cloud.
TEST(StereoDepthComponent, RogueCameraOversizedAndInconsistentFramesAreDropped) {
  rt::ContextOptions rogue;
  rogue.domain_id = std::atoi(std::getenv("KESTREL_DOMAIN_ID"));
  rogue.dds_config = cyclone_config_without_sample_limit();
  Camera camera(rogue);
  Child launcher = launch_depth("qos: keep_all, max_disparity: 64, max_image_width: 640, max_image_height: 480");
  KillAtExit guard{launcher};
  ASSERT_TRUE(camera.frames.wait_for_remote_subscribers(1, 60)) << read_file(launcher.log_path);
  const int w = 320, h = 240;
  auto stamp_of = [](uint64_t k) { return kEpochNs + static_cast<int64_t>(k) * 100'000'000LL; };
  cv::Mat left, right;
  plane_pair(w, h, 16.0, 7, &left, &right);
  ASSERT_TRUE(camera.process(make_frame(left, right, stamp_of(0), 0), 60, 2.0)) << read_file(launcher.log_path);

  std::vector<std::shared_ptr<Frame>> bad;
  {
    cv::Mat l, r;
    plane_pair(800, 600, 16.0, 8, &l, &r);
    bad.push_back(make_frame(l, r, stamp_of(1), 1));
  }
  {
    auto f = make_frame(left, right, stamp_of(2), 2);  // 4 KB rows for 320 pixels, data to match
    f->left.step = 4096;
    rt::resize_sequence(f->left.data, static_cast<size_t>(4096) * h);
    bad.push_back(f);
  }
  {
    auto f = make_frame(left, right, stamp_of(3), 3);  // 100 bytes beyond step * height
    rt::resize_sequence(f->right.data, static_cast<size_t>(w) * h + 100);
    bad.push_back(f);
  }
  for (const auto& f : bad) camera.frames.publish(f);
  ASSERT_TRUE(eventually(
      [&] {
        std::lock_guard<std::mutex> lock(camera.mutex);
        return camera.last_stats && rt::get_string(camera.last_stats->status).find("3 bad frames dropped") != std::string::npos;
      },
      30))
      << read_file(launcher.log_path);

  const double rss_before = peak_rss_mib(launcher.pid);
  {
    const cv::Mat big(3000, 6000, CV_8UC1, cv::Scalar(128));
    const auto f = make_frame(big, big, stamp_of(4), 4);
    ASSERT_GT(f->left.data._length + f->right.data._length, 32u << 20);
    camera.frames.publish(f);
  }
  const bool dropped =
      eventually([&] { return read_file(launcher.log_path).find("dropping oversize") != std::string::npos; }, 30);
  std::printf("36 MB frame above MaxSampleSize: stereo_depth peak RSS %.1f MiB before, %.1f MiB after\n", rss_before,
              peak_rss_mib(launcher.pid));
  ASSERT_TRUE(dropped) << "no Cyclone warning for the 36 MB frame\n" << read_file(launcher.log_path);

  plane_pair(w, h, 20.0, 9, &left, &right);
  const auto cloud = camera.process(make_frame(left, right, stamp_of(5), 5), 60);
  ASSERT_TRUE(cloud) << "the component must keep serving\n" << read_file(launcher.log_path);
  expect_plane(*cloud, 20.0, static_cast<size_t>(w * h / 2));
  EXPECT_TRUE(alive(launcher.pid));
  for (uint64_t k = 1; k <= 4; ++k) EXPECT_FALSE(camera.cloud_at(stamp_of(k))) << "bad frame " << k << " gave a cloud";
  ASSERT_TRUE(eventually(
      [&] {
        std::lock_guard<std::mutex> lock(camera.mutex);
        return camera.last_stats && rt::get_string(camera.last_stats->status).find("ok: 2 frames") != std::string::npos;
      },
      10));
  {
    std::lock_guard<std::mutex> lock(camera.mutex);
    EXPECT_NE(rt::get_string(camera.last_stats->status).find("3 bad frames dropped"), std::string::npos)
        << rt::get_string(camera.last_stats->status) << ": the 36 MB frame must not reach the component";
  }
  const std::string log = read_file(launcher.log_path);
  for (const std::string& expect :
       {std::string("stereo/frame.left: width/height: 800x600 exceeds max_image_width x max_image_height 640x480"),
        std::string("stereo/frame.left: step: row step 4096 exceeds width * pixel size 320"),
        "stereo/frame.right: data: holds " + std::to_string(w * h + 100) + " bytes, step * height = " +
            std::to_string(w * h)})
    EXPECT_NE(log.find(expect), std::string::npos) << expect << "\n" << log;

  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
}

TEST(StereoDepthComponent, InvalidParametersAreRejectedNamingTheKey) {
  const std::string dir = test_dir("stereo-it");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"max_disparity: 50", "max_disparity"}, {"method: census", "method"}, {"p1: 100, p2: 50", "p2"},
      {"max_range_m: 5, min_range_m: 6", "min_range_m"}, {"speckel: 10", "speckel: unknown parameter"}};
  for (const auto& [params, expect] : cases) {
    write_file(dir + "/bad.yaml", depth_yaml(params));
    std::string out;
    EXPECT_EQ(run({kestrel_bin(), "launch", dir + "/bad.yaml"}, &out, 30), 3) << params << "\n" << out;
    EXPECT_NE(out.find(expect), std::string::npos) << params << "\n" << out;
  }
}

// 640x480 frames through DDS between two processes, lockstep: prints the round trip (publish ->
// points received) and the component's own stage timings. Measurement only, no timing asserts.
class Measure640x480ThroughDds : public ::testing::TestWithParam<std::string> {};

TEST_P(Measure640x480ThroughDds, RoundTripAndStageTimings) {
  Camera camera;
  Child launcher = launch_depth("qos: keep_all, method: " + GetParam());
  ASSERT_TRUE(camera.frames.wait_for_remote_subscribers(1, 60)) << read_file(launcher.log_path);
  const int w = 640, h = 480, n = 12;
  std::vector<double> round_trip_ms;
  size_t points = 0;
  for (int k = 0; k < n; ++k) {
    cv::Mat left, right;
    plane_pair(w, h, 16.0 + k % 4, static_cast<uint32_t>(k + 1), &left, &right);
    const auto frame = make_frame(left, right, kEpochNs + k * 100'000'000LL, static_cast<uint64_t>(k));
    const auto t0 = std::chrono::steady_clock::now();
    const auto cloud = camera.process(frame, 60, k == 0 ? 2.0 : 1e9);
    ASSERT_TRUE(cloud) << read_file(launcher.log_path);
    if (k > 0) round_trip_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    expect_plane(*cloud, 16.0 + k % 4, static_cast<size_t>(w * h / 2));
    points = cloud->width;
  }
  std::printf("stereo_depth 640x480 %s 64 d through DDS: round trip median %.1f ms (n=%zu), %zu points\n",
              GetParam().c_str(), median(round_trip_ms), round_trip_ms.size(), points);
  ASSERT_TRUE(eventually(
      [&] {
        std::lock_guard<std::mutex> lock(camera.mutex);
        if (!camera.last_stats) return false;
        for (uint32_t i = 0; i < camera.last_stats->timings._length; ++i)
          if (rt::get_string(camera.last_stats->timings._buffer[i].name) == "total" &&
              camera.last_stats->timings._buffer[i].count >= static_cast<uint64_t>(n))
            return true;
        return false;
      },
      10));
  {
    std::lock_guard<std::mutex> lock(camera.mutex);
    for (uint32_t i = 0; i < camera.last_stats->timings._length; ++i) {
      const auto& t = camera.last_stats->timings._buffer[i];
      std::printf("  component stage %-10s median %.1f ms  p95 %.1f ms  (n=%llu)\n", t.name, t.median_ms, t.p95_ms,
                  static_cast<unsigned long long>(t.count));
    }
  }
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(wait_exit(launcher, 20), 0) << read_file(launcher.log_path);
}

INSTANTIATE_TEST_SUITE_P(Methods, Measure640x480ThroughDds, ::testing::Values("sgm", "bm-sad"),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param == "sgm" ? std::string("sgm") : std::string("bm_sad");
                         });

}  // namespace
}  // namespace kestrel::test
