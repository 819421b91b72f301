// Rectification of real, distorted EuRoC pairs with the raw calibration from the datasets
// reader: matched ORB features must end up on the same row.
#include <gtest/gtest.h>

#include <opencv2/features2d.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "kestrel/datasets/euroc.h"
#include "kestrel/stereo_depth/calibration.h"
#include "kestrel/stereo_depth/disparity.h"
#include "kestrel/stereo_depth/image_io.h"
#include "kestrel/stereo_depth/rectifier.h"

namespace ks = kestrel::stereo;

namespace {

const std::string kDir = "../shared/data/euroc-V1_01-micro/mav0/";

std::vector<double> matched_abs_dy(const cv::Mat& l, const cv::Mat& r) {
  auto orb = cv::ORB::create(2000);
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  orb->detectAndCompute(l, cv::noArray(), kl, dl);
  orb->detectAndCompute(r, cv::noArray(), kr, dr);
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_HAMMING).knnMatch(dl, dr, knn, 2);
  std::vector<double> dy;
  for (const auto& m : knn) {
    if (m.size() < 2 || m[0].distance > 0.7f * m[1].distance || m[0].distance > 50) continue;
    const auto& a = kl[m[0].queryIdx].pt;
    const auto& b = kr[m[0].trainIdx].pt;
    if (a.x - b.x < -1 || a.x - b.x > 120) continue;  // plausible disparity only (no row filter!)
    dy.push_back(std::fabs(a.y - b.y));
  }
  return dy;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

TEST(EurocRectification, RealPairsAreRowAligned) {
  if (!std::ifstream(kDir + "cam0/sensor.yaml").good()) GTEST_SKIP() << "EuRoC excerpt absent: " << kDir;
  const auto cam0 = kestrel::datasets::load_euroc_camera(kDir + "cam0/sensor.yaml");
  const auto cam1 = kestrel::datasets::load_euroc_camera(kDir + "cam1/sensor.yaml");
  const auto calib = kestrel::datasets::euroc_stereo_calibration(cam0, cam1);
  ASSERT_TRUE(calib.has_raw);
  ASSERT_FALSE(calib.rectified);
  const ks::Rectifier rect(calib);
  ASSERT_FALSE(rect.is_identity());
  EXPECT_NEAR(rect.rectified_calibration().baseline_m, 0.11, 0.01);  // VI-sensor: ~11 cm
  const auto left = ks::glob_sorted(kDir + "cam0/data/*.png");
  ASSERT_GE(left.size(), 10u);
  std::vector<double> dy_rect, dy_raw;
  for (size_t i = 0; i < left.size(); i += 30) {
    const std::string name = left[i].substr(left[i].find_last_of('/') + 1);
    const cv::Mat l = ks::load_gray(left[i]), r = ks::load_gray(kDir + "cam1/data/" + name);
    cv::Mat lr, rr;
    rect.rectify(l, r, &lr, &rr);
    const auto a = matched_abs_dy(lr, rr), b = matched_abs_dy(l, r);
    dy_rect.insert(dy_rect.end(), a.begin(), a.end());
    dy_raw.insert(dy_raw.end(), b.begin(), b.end());
  }
  ASSERT_GT(dy_rect.size(), 100u);
  std::printf("EuRoC ORB matches: %zu rectified, median |dy| %.3f px (raw %.3f px)\n", dy_rect.size(),
              median(dy_rect), median(dy_raw));
  EXPECT_LT(median(dy_rect), 0.5);
  EXPECT_LT(median(dy_rect), median(dy_raw));  // rectification is what aligns them
  // And a disparity map of a rectified real pair is mostly dense.
  cv::Mat lr, rr;
  const std::string name = left[0].substr(left[0].find_last_of('/') + 1);
  rect.rectify(ks::load_gray(left[0]), ks::load_gray(kDir + "cam1/data/" + name), &lr, &rr);
  const cv::Mat d = ks::DisparityMatcher().compute(lr, rr);
  long valid = 0;
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) valid += std::isfinite(d.at<float>(y, x));
  EXPECT_GT(static_cast<double>(valid) / d.total(), 0.4);
}
