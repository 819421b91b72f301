// KITTI odometry reader on a generated fixture in the official layout
// (dataset/sequences/00/{image_0,image_1,times.txt,calib.txt}, dataset/poses/00.txt).
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <random>

#include "kestrel/datasets/dataset.h"
#include "kestrel/datasets/kitti.h"
#include "test_util.h"

namespace kestrel::datasets {
namespace {

using testing::TempDir;
namespace fs = std::filesystem;

// Values of KITTI odometry sequence 00's calib.txt (gray cameras P0/P1, colour P2/P3).
const char* kCalib =
    "P0: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 0.000000000000e+00 "
    "7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 0.000000000000e+00\n"
    "P1: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.861448000000e+02 0.000000000000e+00 "
    "7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 0.000000000000e+00\n"
    "P2: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 4.538225000000e+01 0.000000000000e+00 "
    "7.188560000000e+02 1.852157000000e+02 -1.130887000000e-01 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 3.779761000000e-03\n"
    "P3: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.372877000000e+02 0.000000000000e+00 "
    "7.188560000000e+02 1.852157000000e+02 2.369057000000e+00 0.000000000000e+00 0.000000000000e+00 "
    "1.000000000000e+00 4.915215000000e-03\n"
    "Tr: 4.276802385584e-04 -9.999672484946e-01 -8.084491683471e-03 -1.198459927713e-02 "
    "-7.210626507497e-03 8.081198471645e-03 -9.999413164504e-01 -5.403984729748e-02 "
    "9.999738645903e-01 4.859485810390e-04 -7.206933692422e-03 -2.921968648686e-01\n";

constexpr int kFrames = 6;
constexpr int kWidth = 124, kHeight = 38;  // small, odd-ish size

class KittiFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    seq_ = tmp_ / "sequences/00";
    fs::create_directories(seq_ + "/image_0");
    fs::create_directories(seq_ + "/image_1");
    fs::create_directories(tmp_ / "poses");
    testing::write_file(seq_ + "/calib.txt", kCalib);
    std::mt19937 rng(42);
    std::string times, poses;
    for (int i = 0; i < kFrames; ++i) {
      cv::Mat left(kHeight, kWidth, CV_8UC1);
      cv::randu(left, 0, 256);
      cv::Mat right = cv::Mat::zeros(left.size(), CV_8UC1);
      left.colRange(3, kWidth).copyTo(right.colRange(0, kWidth - 3));  // disparity 3 px
      char name[32];
      std::snprintf(name, sizeof(name), "/%06d.png", i);
      ASSERT_TRUE(cv::imwrite(seq_ + "/image_0" + name, left));
      ASSERT_TRUE(cv::imwrite(seq_ + "/image_1" + name, right));
      lefts_.push_back(left);
      char line[256];
      std::snprintf(line, sizeof(line), "%e\n", i * 0.1036);
      times += line;
      std::snprintf(line, sizeof(line), "1 0 0 %d 0 1 0 0 0 0 1 %g\n", i, 0.8 * i);
      poses += line;
    }
    testing::write_file(seq_ + "/times.txt", times);
    testing::write_file(tmp_ / "poses/00.txt", poses);
  }
  TempDir tmp_;
  std::string seq_;
  std::vector<cv::Mat> lefts_;
};

TEST_F(KittiFixture, ReadsFramesCalibrationAndPoses) {
  EXPECT_TRUE(is_kitti_dir(seq_));
  EXPECT_EQ(detect_format(seq_), "kitti");
  KittiSource source(seq_);
  const StereoCalibration& c = source.calibration();
  EXPECT_TRUE(c.rectified);
  EXPECT_FALSE(c.has_raw);
  EXPECT_DOUBLE_EQ(c.fx, 718.856);
  EXPECT_DOUBLE_EQ(c.cx, 607.1928);
  EXPECT_DOUBLE_EQ(c.cy, 185.2157);
  EXPECT_NEAR(c.baseline_m, 386.1448 / 718.856, 1e-12);  // 0.5372 m
  EXPECT_EQ(c.width, kWidth);
  EXPECT_EQ(c.height, kHeight);
  EXPECT_DOUBLE_EQ(c.right.P[3], -c.fx * c.baseline_m);
  EXPECT_EQ(source.size_hint(), static_cast<size_t>(kFrames));

  int n = 0;
  while (auto s = source.next()) {
    EXPECT_EQ(s->sequence, n);
    EXPECT_EQ(s->t_ns, std::llround(n * 0.1036 * 1e9));
    EXPECT_EQ(cv::norm(s->left, lefts_[n], cv::NORM_INF), 0.0);
    EXPECT_EQ(s->right.at<uint8_t>(10, 20), lefts_[n].at<uint8_t>(10, 23));
    ++n;
  }
  EXPECT_EQ(n, kFrames);
  ASSERT_EQ(source.ground_truth().size(), static_cast<size_t>(kFrames));
  EXPECT_DOUBLE_EQ(source.ground_truth()[4].t, 4 * 0.1036);
  EXPECT_NEAR(source.ground_truth()[4].T_world_body.translation().z(), 3.2, 1e-12);
  EXPECT_NEAR(source.ground_truth()[4].T_world_body.translation().x(), 4.0, 1e-12);
}

TEST_F(KittiFixture, ExplicitPosesPathAndCountMismatch) {
  const std::string other = tmp_ / "other_poses.txt";
  testing::write_file(other, "1 0 0 0 0 1 0 0 0 0 1 0\n");
  KittiOptions o;
  o.poses_path = other;
  try {
    KittiSource source(seq_, o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), other);
    EXPECT_NE(std::string(e.what()).find("1 poses"), std::string::npos) << e.what();
  }
}

TEST_F(KittiFixture, MissingAndCorruptImagesFollowThePolicy) {
  fs::remove(seq_ + "/image_1/000002.png");
  testing::write_file(seq_ + "/image_0/000004.png", "not a png at all");
  KittiOptions skip;
  KittiSource a(seq_, skip);
  int n = 0;
  while (a.next()) ++n;
  EXPECT_EQ(n, kFrames - 2);
  ASSERT_EQ(a.stats().problems.size(), 2u);
  EXPECT_NE(a.stats().problems[0].find("image_1/000002.png"), std::string::npos);
  EXPECT_NE(a.stats().problems[1].find("image_0/000004.png"), std::string::npos);
  KittiOptions stop;
  stop.on_error = ErrorPolicy::kStop;
  KittiSource b(seq_, stop);
  n = 0;
  while (b.next()) ++n;
  EXPECT_EQ(n, 2);
  ASSERT_TRUE(b.error());
  EXPECT_EQ(b.error()->field(), "image");
}

TEST_F(KittiFixture, MalformedTimeLineIsAFrameProblem) {
  auto lines = testing::read_lines(seq_ + "/times.txt");
  lines[3] = "nan";
  std::string text;
  for (const auto& l : lines) text += l + "\n";
  testing::write_file(seq_ + "/times.txt", text);
  KittiSource source(seq_);
  int n = 0;
  while (source.next()) ++n;
  EXPECT_EQ(n, kFrames - 1);
  ASSERT_EQ(source.stats().problems.size(), 1u);
  EXPECT_NE(source.stats().problems[0].find("times.txt:4: time"), std::string::npos) << source.stats().problems[0];
  EXPECT_EQ(source.ground_truth().size(), static_cast<size_t>(kFrames - 1));
}

TEST(KittiCalib, BadCalibFilesNameTheField) {
  TempDir tmp;
  struct Case {
    std::string text, field;
  } cases[] = {{"P0: 1 0 0 0 0 1 0 0 0 0 1\nP1: 1 0 0 -1 0 1 0 0 0 0 1 0\n", "P0"},
               {"P0: 1 0 0 0 0 1 0 0 0 0 1 0\n", "P1"},
               {"P0: 1 0 0 0 0 1 0 0 0 0 1 0\nP1: 1 0 0 nan 0 1 0 0 0 0 1 0\n", "P1"},
               {"P0: 1 0 0 0 0 1 0 0 0 0 1 0\nP1: 1 0 0 x 0 1 0 0 0 0 1 0\n", "P1"},
               {"P0: 1 0 0 0 0 1 0 0 0 0 1 0\nP1: 1 0 0 5 0 1 0 0 0 0 1 0\n", "P1"},  // negative baseline
               {"garbage line\n", "row"}};
  for (const auto& c : cases) {
    const std::string path = tmp / "calib.txt";
    testing::write_file(path, c.text);
    try {
      parse_kitti_calib(path);
      ADD_FAILURE() << "expected InputError for: " << c.text;
    } catch (const InputError& e) {
      EXPECT_EQ(e.source(), path);
      EXPECT_EQ(e.field(), c.field) << e.what();
    }
  }
  EXPECT_THROW(parse_kitti_calib(tmp / "absent.txt"), InputError);
}

}  // namespace
}  // namespace kestrel::datasets
