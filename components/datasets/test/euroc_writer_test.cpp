// EurocWriter round trips through EurocSource: raw real-data calibration and rectified input.
#include "kestrel/datasets/euroc_writer.h"

#include <gtest/gtest.h>

#include "kestrel/datasets/euroc.h"
#include "test_util.h"

namespace kestrel::datasets {
namespace {

using testing::TempDir;

TEST(EurocWriter, RoundTripOfRealFramesAndRawCalibration) {
  KESTREL_REQUIRE_EUROC();
  TempDir src_dir, out_dir;
  testing::copy_euroc_subset(src_dir.path(), 4);
  EurocSource src(src_dir.path());
  std::vector<StereoSample> written;
  {
    EurocWriter writer(out_dir.path(), src.calibration(), src.T_body_left(), 20.0);
    while (auto s = src.next()) {
      writer.write(*s);
      written.push_back(*s);
    }
    EXPECT_EQ(writer.frames_written(), 4u);
  }
  EurocSource back(out_dir.path());
  EXPECT_FALSE(back.prerectified());
  const StereoCalibration& a = src.calibration();
  const StereoCalibration& b = back.calibration();
  EXPECT_TRUE(b.has_raw);
  for (int i = 0; i < 9; ++i) {
    EXPECT_NEAR(a.left.K[i], b.left.K[i], 1e-9);
    EXPECT_NEAR(a.right.K[i], b.right.K[i], 1e-9);
    EXPECT_NEAR(a.R_left_to_right[i], b.R_left_to_right[i], 1e-9);
  }
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a.T_left_to_right[i], b.T_left_to_right[i], 1e-9);
  ASSERT_EQ(b.left.D.size(), a.left.D.size());
  for (size_t i = 0; i < a.left.D.size(); ++i) EXPECT_DOUBLE_EQ(a.left.D[i], b.left.D[i]);
  EXPECT_NEAR(a.baseline_m, b.baseline_m, 1e-9);
  EXPECT_TRUE(back.T_body_left().isApprox(src.T_body_left(), 1e-9));
  size_t n = 0;
  while (auto s = back.next()) {
    ASSERT_LT(n, written.size());
    EXPECT_EQ(s->t_ns, written[n].t_ns);
    EXPECT_EQ(cv::norm(s->left, written[n].left, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(s->right, written[n].right, cv::NORM_INF), 0.0);
    ++n;
  }
  EXPECT_EQ(n, 4u);
  EXPECT_THROW(EurocWriter(out_dir.path(), a), InputError);  // never overwrites a sequence
}

TEST(EurocWriter, RectifiedInputGetsCalibYamlAndGroundTruth) {
  TempDir out;
  const StereoCalibration c = testing::rectified_calibration(32, 24, 100.0, 0.2);
  Trajectory gt(3);
  {
    EurocWriter writer(out.path(), c);
    for (int i = 0; i < 3; ++i) {
      StereoSample s;
      s.t_ns = 1'000'000'000 + i * 50'000'000;
      s.left = cv::Mat(24, 32, CV_8UC1, cv::Scalar(10 * i));
      s.right = cv::Mat(24, 32, CV_8UC1, cv::Scalar(10 * i + 1));
      writer.write(s);
      gt[i].t = s.t_ns * 1e-9;
      gt[i].T_world_body.translation() = Eigen::Vector3d(i, 0, 0);
    }
    StereoSample old;
    old.t_ns = 5;
    old.left = old.right = cv::Mat(24, 32, CV_8UC1);
    EXPECT_THROW(writer.write(old), std::invalid_argument);
    writer.write_ground_truth(gt);
  }
  EurocSource back(out.path());
  EXPECT_TRUE(back.prerectified());
  EXPECT_DOUBLE_EQ(back.calibration().baseline_m, 0.2);
  ASSERT_EQ(back.ground_truth().size(), 3u);
  EXPECT_NEAR(back.ground_truth()[2].T_world_body.translation().x(), 2.0, 1e-9);
  // The sensor.yaml pair alone (without calib.yaml) describes the same rectified rig.
  const EurocCamera cam0 = load_euroc_camera(out / "mav0/cam0/sensor.yaml");
  const EurocCamera cam1 = load_euroc_camera(out / "mav0/cam1/sensor.yaml");
  EXPECT_NEAR((cam1.T_body_sensor.translation() - cam0.T_body_sensor.translation()).norm(), 0.2, 1e-12);
  int n = 0;
  while (auto s = back.next()) EXPECT_EQ(s->right.at<uint8_t>(0, 0), 10 * n++ + 1);
  EXPECT_EQ(n, 3);
}

}  // namespace
}  // namespace kestrel::datasets
