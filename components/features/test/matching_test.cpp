// Matching: SIMD kernels equal the scalar definition, ratio/mutual filters, stereo and
// windowed constraints, FLANN agreement, real stereo matching on a Middlebury pair.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <numeric>
#include <random>

#include "kestrel/features/features.h"
#include "kestrel/features/matching.h"
#include "test_data.h"

namespace kf = kestrel::features;
using kf::test::have;
using kf::test::kData;

namespace {
kf::FeatureSet random_set(int n, int cols, bool binary, std::mt19937& rng) {
  kf::FeatureSet s;
  s.binary = binary;
  s.descriptors.create(n, cols, binary ? CV_8U : CV_32F);
  std::uniform_real_distribution<float> u(-1, 1);
  std::uniform_int_distribution<int> b(0, 255);
  std::uniform_real_distribution<float> pos(0, 600);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < cols; ++j) {
      if (binary) s.descriptors.at<uint8_t>(i, j) = uint8_t(b(rng));
      else s.descriptors.at<float>(i, j) = u(rng);
    }
    s.keypoints.emplace_back(cv::Point2f(pos(rng), pos(rng) * 0.8f), 10.f);
  }
  return s;
}
}  // namespace

TEST(Matching, KernelsEqualOpenCVNorms) {
  std::mt19937 rng(7);
  for (int cols : {64, 128, 61}) {
    auto a = random_set(20, cols, false, rng), b = random_set(20, cols, false, rng);
    for (int i = 0; i < 20; ++i)
      EXPECT_NEAR(kf::descriptor_distance(a.descriptors, i, b.descriptors, i),
                  cv::norm(a.descriptors.row(i), b.descriptors.row(i), cv::NORM_L2), 1e-4);
  }
  for (int cols : {32, 64, 61}) {
    auto a = random_set(20, cols, true, rng), b = random_set(20, cols, true, rng);
    for (int i = 0; i < 20; ++i)
      EXPECT_EQ(kf::descriptor_distance(a.descriptors, i, b.descriptors, i),
                cv::norm(a.descriptors.row(i), b.descriptors.row(i), cv::NORM_HAMMING));
  }
  std::printf("SIMD path: %s\n", kf::simd_path().c_str());
  EXPECT_FALSE(kf::simd_path().empty());
}

TEST(Matching, BruteForceRecoversPermutationWithRatioAndMutual) {
  std::mt19937 rng(3);
  for (bool binary : {false, true}) {
    auto a = random_set(300, binary ? 32 : 64, binary, rng);
    // b = a permuted plus small noise, plus 100 distractors.
    std::vector<int> perm(300);
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    kf::FeatureSet b = random_set(400, a.descriptors.cols, binary, rng);
    std::normal_distribution<float> noise(0, 0.02f);
    for (int i = 0; i < 300; ++i) {
      a.descriptors.row(i).copyTo(b.descriptors.row(perm[i]));
      if (!binary)
        for (int j = 0; j < b.descriptors.cols; ++j) b.descriptors.at<float>(perm[i], j) += noise(rng);
      else
        b.descriptors.at<uint8_t>(perm[i], 0) ^= 1;  // one bit flipped
    }
    const auto m = kf::match_brute_force(a, b);
    EXPECT_EQ(m.size(), 300u) << binary;
    for (const auto& x : m) EXPECT_EQ(x.train, perm[x.query]);
    // FLANN finds (nearly) the same.
    const auto f = kf::match_flann(a, b);
    int agree = 0;
    for (const auto& x : f) agree += x.train == perm[x.query];
    EXPECT_GT(agree, 250) << binary;
    // Unrelated sets: the ratio test rejects almost everything.
    auto c = random_set(300, a.descriptors.cols, binary, rng);
    EXPECT_LT(kf::match_brute_force(a, c).size(), 30u) << binary;
  }
}

TEST(Matching, StereoConstraintRespected) {
  std::mt19937 rng(5);
  auto left = random_set(200, 64, false, rng);
  kf::FeatureSet right = left;
  right.descriptors = left.descriptors.clone();
  for (int i = 0; i < 200; ++i) right.keypoints[i].pt.x -= float(5 + i % 50);  // disparity 5..54
  // Copy 10 of them with a vertical offset of 4 px: must not match.
  for (int i = 0; i < 10; ++i) right.keypoints[i].pt.y += 4;
  kf::StereoMatchOptions so;
  so.max_disparity = 40;
  so.match.max_distance = 0.5;  // a lone candidate passes the ratio test; random ones are ~6 apart
  const auto m = kf::match_stereo(left, right, so);
  for (const auto& x : m) {
    EXPECT_EQ(x.query, x.train);
    EXPECT_GE(x.query, 10);
    const float d = left.keypoints[x.query].pt.x - right.keypoints[x.train].pt.x;
    EXPECT_LE(d, 40);
  }
  int expected = 0;
  for (int i = 10; i < 200; ++i) expected += (5 + i % 50) <= 40;
  EXPECT_EQ(int(m.size()), expected);
}

TEST(Matching, WindowedMatchingUsesPredictions) {
  std::mt19937 rng(9);
  auto a = random_set(100, 64, false, rng);
  kf::FeatureSet b = a;
  b.descriptors = a.descriptors.clone();
  std::vector<cv::Point2f> pred;
  for (int i = 0; i < 100; ++i) {
    b.keypoints[i].pt += cv::Point2f(30, -10);
    pred.push_back(i < 50 ? a.keypoints[i].pt + cv::Point2f(28, -9) : cv::Point2f(-500, -500));
  }
  const auto m = kf::match_in_window(a, b, pred, 5.0);
  EXPECT_EQ(m.size(), 50u);
  for (const auto& x : m) {
    EXPECT_LT(x.query, 50);
    EXPECT_EQ(x.query, x.train);
  }
}

TEST(Matching, RealStereoPairMatchesHaveConsistentDisparity) {
  if (!have("middlebury/cones/left.tif")) GTEST_SKIP() << "cones missing";
  const cv::Mat l = cv::imread(kData + "middlebury/cones/left.tif", cv::IMREAD_GRAYSCALE);
  const cv::Mat r = cv::imread(kData + "middlebury/cones/right.tif", cv::IMREAD_GRAYSCALE);
  const cv::Mat gt = cv::imread(kData + "middlebury/cones/disp_left_gt.tif", cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(l.empty());
  ASSERT_FALSE(gt.empty());
  kf::FeatureExtractor ex(kf::FeatureOptions{});
  const auto fl = ex.process(l), fr = ex.process(r);
  kf::StereoMatchOptions so;
  so.max_disparity = 70;
  const auto m = kf::match_stereo(fl, fr, so);
  int good = 0, known = 0;
  cv::Mat gtf;
  gt.convertTo(gtf, CV_32F);
  for (const auto& x : m) {
    const auto& p = fl.keypoints[x.query].pt;
    const float g = gtf.at<float>(int(std::lround(p.y)), int(std::lround(p.x)));
    if (g <= 0) continue;
    ++known;
    good += std::fabs((p.x - fr.keypoints[x.train].pt.x) - g) < 2.0f;
  }
  std::printf("cones: %zu stereo matches, %d with GT, %d within 2 px\n", m.size(), known, good);
  EXPECT_GT(known, 100);
  EXPECT_GT(good, 0.75 * known);
}
