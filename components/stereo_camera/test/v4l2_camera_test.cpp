// V4L2 path without hardware: clean failures naming the device, buffer conversion,
// time stamp conversion and parameter parsing.
#include "kestrel/stereo_camera/v4l2_camera.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <opencv2/imgcodecs.hpp>

namespace kestrel::stereo_camera {
namespace {

bool exists(const char* path) {
  struct stat st {};
  return ::stat(path, &st) == 0;
}

TEST(V4l2Device, MissingDeviceIsAnInputErrorNamingIt) {
  const std::string path = "/dev/kestrel-no-such-video";
  try {
    V4l2Device device(path, {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), path);
    EXPECT_EQ(e.field(), "device");
    EXPECT_NE(std::string(e.what()).find("cannot open /dev/kestrel-no-such-video: No such file or directory"),
              std::string::npos)
        << e.what();
  }
}

TEST(V4l2Device, NonV4l2FileIsRejected) {
  try {
    V4l2Device device("/dev/null", {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not a V4L2 device"), std::string::npos) << e.what();
  }
}

TEST(V4l2StereoCamera, DefaultDevicesFailCleanlyWithoutHardware) {
  if (exists("/dev/video0")) GTEST_SKIP() << "/dev/video0 exists on this machine";
  V4l2CameraOptions o;
  try {
    V4l2StereoCamera camera(o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open /dev/video0: "), std::string::npos) << e.what();
  }
  o.side_by_side = true;
  o.pixel_format = "BGR3";
  EXPECT_THROW(V4l2StereoCamera{o}, InputError);
}

TEST(V4l2Convert, GreyWithRowPadding) {
  const int w = 5, h = 3, stride = 8;
  std::vector<uint8_t> buf(stride * h, 0xEE);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) buf[y * stride + x] = static_cast<uint8_t>(10 * y + x);
  const cv::Mat m = convert_to_mono8(buf.data(), buf.size(), V4L2_PIX_FMT_GREY, w, h, stride, "dev");
  ASSERT_EQ(m.type(), CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) EXPECT_EQ(m.at<uint8_t>(y, x), 10 * y + x);
  EXPECT_THROW(convert_to_mono8(buf.data(), buf.size() - 4, V4L2_PIX_FMT_GREY, w, h, stride, "dev"), InputError);
}

TEST(V4l2Convert, YuyvTakesLuma) {
  const int w = 4, h = 2;
  std::vector<uint8_t> buf;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      buf.push_back(static_cast<uint8_t>(50 + 10 * y + x));  // Y
      buf.push_back(128);                                  // U or V
    }
  const cv::Mat m = convert_to_mono8(buf.data(), buf.size(), V4L2_PIX_FMT_YUYV, w, h, 0, "dev");
  EXPECT_EQ(m.at<uint8_t>(1, 3), 63);
  EXPECT_EQ(m.at<uint8_t>(0, 0), 50);
}

TEST(V4l2Convert, MjpgDecodesAndChecksSize) {
  cv::Mat img(48, 64, CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<uint8_t>(y, x) = static_cast<uint8_t>(2 * x + y);
  std::vector<uint8_t> jpg;
  ASSERT_TRUE(cv::imencode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 95}));
  const cv::Mat m = convert_to_mono8(jpg.data(), jpg.size(), V4L2_PIX_FMT_MJPEG, 64, 48, 0, "dev");
  EXPECT_LT(cv::norm(m, img, cv::NORM_INF), 12.0);
  EXPECT_THROW(convert_to_mono8(jpg.data(), jpg.size(), V4L2_PIX_FMT_MJPEG, 32, 48, 0, "dev"), InputError);
  std::vector<uint8_t> garbage(500, 0x42);
  EXPECT_THROW(convert_to_mono8(garbage.data(), garbage.size(), V4L2_PIX_FMT_MJPEG, 64, 48, 0, "dev"), InputError);
}

TEST(V4l2Convert, SideBySideSplitsIntoHalves) {
  cv::Mat frame(2, 8, CV_8UC1);
  for (int x = 0; x < 8; ++x) frame.col(x).setTo(x);
  const auto [l, r] = split_side_by_side(frame);
  EXPECT_EQ(l.cols, 4);
  EXPECT_EQ(r.cols, 4);
  EXPECT_EQ(l.at<uint8_t>(1, 3), 3);
  EXPECT_EQ(r.at<uint8_t>(0, 0), 4);
}

TEST(V4l2Timestamp, MonotonicBuffersUseTheDriverStamp) {
  v4l2_buffer b{};
  b.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  b.timestamp.tv_sec = 1234;
  b.timestamp.tv_usec = 567890;
  EXPECT_EQ(v4l2_timestamp_ns(b, 42), 1234'567'890'000);
  b.flags = V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN;
  EXPECT_EQ(v4l2_timestamp_ns(b, 42), 42);
  b.flags = V4L2_BUF_FLAG_TIMESTAMP_COPY;
  EXPECT_EQ(v4l2_timestamp_ns(b, 43), 43);
  EXPECT_GT(monotonic_now_ns(), 0);
}

TEST(V4l2Options, FromParameters) {
  const Parameters p = Parameters::from_string(
      "left_device: /dev/video2\nright_device: /dev/video4\nwidth: 752\nheight: 480\nfps: 20\n"
      "pixel_format: GREY\nexposure_us: 3000\ngain: 16\npair_tolerance_ms: 2.5\nestimate_offset: true\n");
  const V4l2CameraOptions o = V4l2CameraOptions::from_parameters(p);
  EXPECT_EQ(o.left_device, "/dev/video2");
  EXPECT_EQ(o.right_device, "/dev/video4");
  EXPECT_EQ(o.width, 752);
  EXPECT_EQ(o.exposure_us, 3000);
  EXPECT_EQ(o.gain, 16);
  EXPECT_EQ(o.pairing.tolerance_ns, 2'500'000);
  EXPECT_TRUE(o.pairing.estimate_offset);
  EXPECT_NO_THROW(p.reject_unknown());
  EXPECT_THROW(V4l2CameraOptions::from_parameters(Parameters::from_string("pixel_format: RGB\n")), InputError);
  EXPECT_THROW(V4l2CameraOptions::from_parameters(Parameters::from_string("fps: .nan\n")), InputError);
  const Parameters typo = Parameters::from_string("widht: 10\n");
  V4l2CameraOptions::from_parameters(typo);
  EXPECT_THROW(typo.reject_unknown(), InputError);
}

}  // namespace
}  // namespace kestrel::stereo_camera
