#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>

#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include "kestrel/common/error.h"
#include "kestrel/stereo_depth/evaluation.h"
#include "kestrel/stereo_depth/image_io.h"

namespace ks = kestrel::stereo;

namespace {
std::string tmp(const std::string& name) {
  return ::testing::TempDir() + "/kestrel_stereo_" + std::to_string(::getpid()) + "_" + name;
}
void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}
}  // namespace

TEST(Io, PfmRoundTripKeepsValuesAndInvalid) {
  cv::Mat d(7, 11, CV_32F);
  cv::randu(d, -5.0f, 100.0f);
  d.at<float>(2, 3) = std::numeric_limits<float>::quiet_NaN();
  d.at<float>(0, 0) = 0.125f;
  const std::string p = tmp("rt.pfm");
  ks::write_pfm(p, d);
  const cv::Mat back = ks::read_pfm(p);
  ASSERT_EQ(back.size(), d.size());
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      if (std::isnan(d.at<float>(y, x))) {
        EXPECT_TRUE(std::isnan(back.at<float>(y, x)));
      } else {
        EXPECT_EQ(d.at<float>(y, x), back.at<float>(y, x));
      }
    }
  // Stored as +inf (documented convention) and bottom row first.
  std::ifstream in(p, std::ios::binary);
  std::string header((std::istreambuf_iterator<char>(in)), {});
  EXPECT_EQ(header.rfind("Pf\n11 7\n-1.0\n", 0), 0u);
  std::remove(p.c_str());
}

TEST(Io, TruncatedOrMalformedPfmIsInputError) {
  const std::string p = tmp("bad.pfm");
  write_bytes(p, std::string("Pf\n10 10\n-1.0\n") + std::string(40, '\0'));
  EXPECT_THROW(ks::read_pfm(p), kestrel::InputError);
  write_bytes(p, "P6\n10 10\n255\n");
  EXPECT_THROW(ks::read_pfm(p), kestrel::InputError);
  write_bytes(p, "Pf\nten 10\n-1.0\n");
  EXPECT_THROW(ks::read_pfm(p), kestrel::InputError);
  try {
    ks::read_pfm(p);
  } catch (const kestrel::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(p), std::string::npos);  // names the file
  }
  EXPECT_THROW(ks::read_pfm(tmp("missing.pfm")), kestrel::InputError);
  std::remove(p.c_str());
}

TEST(Io, CorruptImageIsInputError) {
  const std::string p = tmp("corrupt.png");
  write_bytes(p, "\x89PNG\r\n\x1a\n this is not really a png");
  EXPECT_THROW(ks::load_gray(p), kestrel::InputError);
  EXPECT_THROW(ks::load_gray(tmp("nope.png")), kestrel::InputError);
  std::remove(p.c_str());
}

TEST(Io, GroundTruthScalesAndUnknownPixels) {
  const std::string p = tmp("gt_x16.png");
  cv::Mat raw(4, 4, CV_8U, cv::Scalar(160));
  raw.at<uint8_t>(1, 1) = 0;
  ASSERT_TRUE(cv::imwrite(p, raw));
  const cv::Mat gt = ks::load_ground_truth(p);  // "x16" in the name -> scale 16
  EXPECT_FLOAT_EQ(gt.at<float>(0, 0), 10.0f);
  EXPECT_TRUE(std::isnan(gt.at<float>(1, 1)));
  EXPECT_FLOAT_EQ(ks::load_ground_truth(p, 4.0).at<float>(0, 0), 40.0f);
  std::remove(p.c_str());
}

TEST(Evaluation, CountsMissingEstimatesAsBad) {
  cv::Mat gt(1, 4, CV_32F, cv::Scalar(10.0f)), est(1, 4, CV_32F);
  est.at<float>(0, 0) = 10.5f;   // good
  est.at<float>(0, 1) = 11.5f;   // bad1 only
  est.at<float>(0, 2) = 13.0f;   // bad1, bad2
  est.at<float>(0, 3) = std::numeric_limits<float>::quiet_NaN();  // missing
  const auto e = ks::evaluate_disparity(est, gt);
  EXPECT_EQ(e.evaluated, 4);
  EXPECT_DOUBLE_EQ(e.bad1, 75.0);
  EXPECT_DOUBLE_EQ(e.bad2, 50.0);
  EXPECT_DOUBLE_EQ(e.bad4, 25.0);
  EXPECT_DOUBLE_EQ(e.density, 75.0);
  EXPECT_NEAR(e.avg_abs_error, (0.5 + 1.5 + 3.0) / 3.0, 1e-9);
  cv::Mat mask(1, 4, CV_8U, cv::Scalar(0));
  mask.at<uint8_t>(0, 0) = 1;
  EXPECT_DOUBLE_EQ(ks::evaluate_disparity(est, gt, mask).bad1, 0.0);
}
