// EuRoC reader on the real V1_01_easy excerpt (read-only original) and on writable copies.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>

#include "kestrel/datasets/dataset.h"
#include "kestrel/datasets/euroc.h"
#include "test_util.h"

namespace kestrel::datasets {
namespace {

using testing::kEurocDir;
using testing::TempDir;

// Reads sensor.yaml with OpenCV's FileStorage: an implementation independent of the reader.
struct CvCamera {
  std::vector<double> T_BS, intrinsics, distortion;
  std::vector<int> resolution;
};
CvCamera read_with_opencv(const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::READ);
  CvCamera c;
  fs["T_BS"]["data"] >> c.T_BS;
  fs["intrinsics"] >> c.intrinsics;
  fs["distortion_coefficients"] >> c.distortion;
  fs["resolution"] >> c.resolution;
  return c;
}

TEST(EurocReal, Reads95PairedFramesAndReportsTheFourMissingImages) {
  KESTREL_REQUIRE_EUROC();
  EurocSource source(kEurocDir);
  const SourceStats& st = source.stats();
  EXPECT_EQ(st.left_rows, 95u);
  EXPECT_EQ(st.right_rows, 99u);
  EXPECT_EQ(st.paired, 95u);
  EXPECT_EQ(st.unpaired_left, 0u);
  EXPECT_EQ(st.unpaired_right, 4u);
  EXPECT_EQ(st.missing_files, 4u);
  EXPECT_EQ(st.missing_unpaired, 4u);
  EXPECT_EQ(st.notes.size(), 4u);
  EXPECT_EQ(source.size_hint(), 95u);

  const auto rows = testing::read_lines(kEurocDir + "/mav0/cam0/data.csv");
  std::vector<int64_t> expected;
  for (const auto& line : rows)
    if (!line.empty() && line[0] != '#') expected.push_back(std::stoll(line.substr(0, line.find(','))));
  size_t n = 0;
  while (auto s = source.next()) {
    ASSERT_LT(n, expected.size());
    EXPECT_EQ(s->t_ns, expected[n]);
    EXPECT_EQ(s->sequence, static_cast<int64_t>(n));
    EXPECT_EQ(s->left.type(), CV_8UC1);
    EXPECT_EQ(s->right.type(), CV_8UC1);
    EXPECT_EQ(s->left.cols, 752);
    EXPECT_EQ(s->left.rows, 480);
    EXPECT_EQ(s->right.size(), s->left.size());
    // Real content, not blank frames.
    EXPECT_GT(cv::mean(s->left)[0], 10.0);
    ++n;
  }
  EXPECT_EQ(n, 95u);
  EXPECT_EQ(st.delivered, 95u);
  EXPECT_EQ(st.skipped, 0u);
  EXPECT_TRUE(st.problems.empty());
  EXPECT_FALSE(source.error());
  EXPECT_FALSE(source.next());  // stays at the end
}

TEST(EurocReal, CalibrationMatchesSensorYaml) {
  KESTREL_REQUIRE_EUROC();
  EurocSource source(kEurocDir);
  const StereoCalibration& c = source.calibration();
  const CvCamera cam0 = read_with_opencv(kEurocDir + "/mav0/cam0/sensor.yaml");
  const CvCamera cam1 = read_with_opencv(kEurocDir + "/mav0/cam1/sensor.yaml");
  ASSERT_EQ(cam0.T_BS.size(), 16u);
  ASSERT_EQ(cam0.intrinsics.size(), 4u);
  EXPECT_TRUE(c.has_raw);
  EXPECT_FALSE(c.rectified);
  EXPECT_EQ(c.width, cam0.resolution[0]);
  EXPECT_EQ(c.height, cam0.resolution[1]);
  for (const auto& [model, cam] : {std::pair{&c.left, &cam0}, std::pair{&c.right, &cam1}}) {
    EXPECT_DOUBLE_EQ(model->K[0], cam->intrinsics[0]);
    EXPECT_DOUBLE_EQ(model->K[4], cam->intrinsics[1]);
    EXPECT_DOUBLE_EQ(model->K[2], cam->intrinsics[2]);
    EXPECT_DOUBLE_EQ(model->K[5], cam->intrinsics[3]);
    EXPECT_EQ(model->K[1], 0.0);
    EXPECT_EQ(model->K[8], 1.0);
    ASSERT_EQ(model->D.size(), cam->distortion.size());
    for (size_t i = 0; i < model->D.size(); ++i) EXPECT_DOUBLE_EQ(model->D[i], cam->distortion[i]);
    EXPECT_EQ(model->distortion_model, "plumb_bob");
  }
  // R, T left->right from the two T_BS (x_right = R x_left + T).
  cv::Mat T0 = cv::Mat(cam0.T_BS).reshape(1, 4), T1 = cv::Mat(cam1.T_BS).reshape(1, 4);
  cv::Mat T10 = T1.inv() * T0;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(c.R_left_to_right[3 * r + k], T10.at<double>(r, k), 1e-6);
    EXPECT_NEAR(c.T_left_to_right[r], T10.at<double>(r, 3), 1e-6);
  }
  const double b = std::sqrt(c.T_left_to_right[0] * c.T_left_to_right[0] + c.T_left_to_right[1] * c.T_left_to_right[1] +
                             c.T_left_to_right[2] * c.T_left_to_right[2]);
  EXPECT_NEAR(b, 0.110, 0.002);
  EXPECT_LT(c.T_left_to_right[0], -0.10);  // right camera on +x of the left: points move to -x
  EXPECT_NEAR(c.baseline_m, b, 1e-6);
  EXPECT_GT(c.fx, 400.0);
  EXPECT_LT(c.fx, 480.0);
  // Body frame pose of cam0 is T_BS of cam0.
  EXPECT_NEAR(source.T_body_left().translation().x(), cam0.T_BS[3], 1e-9);
}

// The calibration must be exactly what cv::stereoRectify needs: a 3D point projected through the
// raw models (distortion included) and undistorted with R1/P1, R2/P2 lands on the same row, with
// disparity fx * B / Z.
TEST(EurocReal, RawCalibrationRectifiesConsistently) {
  KESTREL_REQUIRE_EUROC();
  EurocSource source(kEurocDir);
  const StereoCalibration& c = source.calibration();
  auto mat = [](const double* data, int rows, int cols) { return cv::Mat(rows, cols, CV_64F, const_cast<double*>(data)).clone(); };
  const cv::Mat K1 = mat(c.left.K.data(), 3, 3), K2 = mat(c.right.K.data(), 3, 3);
  const cv::Mat D1 = mat(c.left.D.data(), 1, 4), D2 = mat(c.right.D.data(), 1, 4);
  const cv::Mat R = mat(c.R_left_to_right.data(), 3, 3), T = mat(c.T_left_to_right.data(), 3, 1);
  const cv::Mat R1 = mat(c.left.R.data(), 3, 3), R2 = mat(c.right.R.data(), 3, 3);
  const cv::Mat P1 = mat(c.left.P.data(), 3, 4), P2 = mat(c.right.P.data(), 3, 4);
  std::vector<cv::Point3d> pts;
  for (double z : {1.5, 3.0, 6.0})
    for (double x : {-0.6, 0.0, 0.5})
      for (double y : {-0.4, 0.1, 0.3}) pts.emplace_back(x * z / 1.5, y * z / 1.5, z);
  std::vector<cv::Point2d> uv1, uv2, r1, r2;
  cv::Mat rvec0 = cv::Mat::zeros(3, 1, CV_64F), tvec0 = cv::Mat::zeros(3, 1, CV_64F), rvec;
  cv::Rodrigues(R, rvec);
  cv::projectPoints(pts, rvec0, tvec0, K1, D1, uv1);
  cv::projectPoints(pts, rvec, T, K2, D2, uv2);
  cv::undistortPoints(uv1, r1, K1, D1, R1, P1);
  cv::undistortPoints(uv2, r2, K2, D2, R2, P2);
  for (size_t i = 0; i < pts.size(); ++i) {
    EXPECT_NEAR(r1[i].y, r2[i].y, 0.05) << "point " << i;
    // Depth in the rectified left frame: rotate by R1.
    const cv::Mat X = R1 * (cv::Mat_<double>(3, 1) << pts[i].x, pts[i].y, pts[i].z);
    EXPECT_NEAR(r1[i].x - r2[i].x, c.fx * c.baseline_m / X.at<double>(2), 0.05) << "point " << i;
  }
}

TEST(EurocReal, RawCalibrationSurvivesCalibYamlRoundTrip) {
  KESTREL_REQUIRE_EUROC();
  EurocSource source(kEurocDir);
  TempDir tmp;
  source.calibration().save(tmp / "raw_calib.yaml");
  const StereoCalibration back = StereoCalibration::load(tmp / "raw_calib.yaml");
  const StereoCalibration& c = source.calibration();
  EXPECT_TRUE(back.has_raw);
  EXPECT_FALSE(back.rectified);
  EXPECT_NEAR(back.baseline_m, c.baseline_m, 1e-9);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(back.right.K[i], c.right.K[i], 1e-9);
  for (int i = 0; i < 12; ++i) EXPECT_NEAR(back.right.P[i], c.right.P[i], 1e-6);
  ASSERT_EQ(back.left.D.size(), 4u);
  EXPECT_NEAR(back.left.D[0], c.left.D[0], 1e-12);
  EXPECT_NEAR(back.T_left_to_right[0], c.T_left_to_right[0], 1e-12);
}

TEST(EurocReal, GroundTruthFromTumFileSpansTheImages) {
  KESTREL_REQUIRE_EUROC();
  EurocOptions o;
  o.ground_truth_path = kEurocDir + "/groundtruth/V1_01_easy_vicon2gt_tum.txt";
  EurocSource source(kEurocDir, o);
  ASSERT_TRUE(source.has_ground_truth());
  const Trajectory& gt = source.ground_truth();
  EXPECT_EQ(gt.size(), 2895u);
  const double first = source.stats().first_t_ns * 1e-9, last = source.stats().last_t_ns * 1e-9;
  EXPECT_NEAR(first, 1403715273.262143, 1e-5);
  EXPECT_LE(gt.front().t, first + 1e-4);
  EXPECT_GE(gt.back().t, last);
  EXPECT_NEAR(gt.front().T_world_body.translation().x(), 0.878895, 1e-6);
}

TEST(EurocCopy, GroundTruthFromStateGroundtruthCsvIsFoundAutomatically) {
  KESTREL_REQUIRE_EUROC();
  TempDir tmp;
  testing::copy_euroc_subset(tmp.path(), 3);
  std::filesystem::create_directories(tmp / "mav0/state_groundtruth_estimate0");
  std::filesystem::copy_file(kEurocDir + "/groundtruth/V1_01_easy_vicon2gt.csv",
                             tmp / "mav0/state_groundtruth_estimate0/data.csv");
  EurocSource source(tmp.path());
  ASSERT_EQ(source.ground_truth().size(), 2895u);
  EXPECT_NEAR(source.ground_truth().front().t, 1403715273.262143, 1e-5);
  // Same poses as the TUM file (quaternion order differs between the formats).
  const Trajectory tum = read_trajectory(kEurocDir + "/groundtruth/V1_01_easy_vicon2gt_tum.txt", TrajectoryFormat::kTum);
  EXPECT_TRUE(source.ground_truth()[10].T_world_body.isApprox(tum[10].T_world_body, 1e-5));
}

TEST(EurocCopy, TopLevelCalibYamlMarksAPrerectifiedSequence) {
  KESTREL_REQUIRE_EUROC();
  TempDir tmp;
  testing::copy_euroc_subset(tmp.path(), 2);
  const StereoCalibration rect = testing::rectified_calibration(752, 480, 420.0, 0.12);
  rect.save(tmp / "calib.yaml");
  EurocSource source(tmp.path());
  EXPECT_TRUE(source.prerectified());
  EXPECT_TRUE(source.calibration().rectified);
  EXPECT_DOUBLE_EQ(source.calibration().fx, 420.0);
  EXPECT_DOUBLE_EQ(source.calibration().baseline_m, 0.12);
  int n = 0;
  while (source.next()) ++n;
  EXPECT_EQ(n, 2);
}

TEST(EurocCopy, DatasetFactoryDetectsFormatAndReadsParameters) {
  KESTREL_REQUIRE_EUROC();
  TempDir tmp;
  testing::copy_euroc_subset(tmp.path(), 2);
  EXPECT_EQ(detect_format(tmp.path()), "euroc");
  EXPECT_EQ(detect_format(tmp / "mav0"), "euroc");
  const Parameters p = Parameters::from_string("path: " + tmp.path() + "\non_error: stop\n");
  auto source = open_stereo_source(p);
  EXPECT_EQ(source->format(), "euroc");
  EXPECT_EQ(source->size_hint(), 2u);
  EXPECT_THROW(detect_format(tmp / "mav0/cam0"), InputError);
  EXPECT_THROW(open_stereo_source(Parameters::from_string("path: " + tmp.path() + "\non_error: maybe\n")),
               InputError);
}

}  // namespace
}  // namespace kestrel::datasets
