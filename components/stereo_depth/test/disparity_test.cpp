#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>
#include <utility>

#include "kestrel/common/error.h"
#include "kestrel/stereo_depth/disparity.h"
#include "kestrel/stereo_depth/evaluation.h"
#include "kestrel/stereo_depth/image_io.h"
#include "test_util.h"

namespace ks = kestrel::stereo;
using ks::test::shifted_pair;

namespace {

struct MethodCase {
  const char* name;
  ks::MatchMethod method;
  int paths;
  ks::SgmCost cost;
};

const MethodCase kMethods[] = {
    {"bm-sad", ks::MatchMethod::kBmSad, 8, ks::SgmCost::kCensus},
    {"bm-ssd", ks::MatchMethod::kBmSsd, 8, ks::SgmCost::kCensus},
    {"bm-ncc", ks::MatchMethod::kBmNcc, 8, ks::SgmCost::kCensus},
    {"sgm-4-census", ks::MatchMethod::kSgm, 4, ks::SgmCost::kCensus},
    {"sgm-8-census", ks::MatchMethod::kSgm, 8, ks::SgmCost::kCensus},
    {"sgm-4-bt", ks::MatchMethod::kSgm, 4, ks::SgmCost::kBirchfieldTomasi},
    {"sgm-8-bt", ks::MatchMethod::kSgm, 8, ks::SgmCost::kBirchfieldTomasi},
};

ks::DisparityOptions options_for(const MethodCase& m) {
  ks::DisparityOptions o;
  o.method = m.method;
  o.sgm_paths = m.paths;
  o.sgm_cost = m.cost;
  o.max_disparity = 32;
  return o;
}

// Error statistics over the interior (away from the borders the matchers cannot see).
struct Stats {
  double density = 0, median_abs = 0, frac_within = 0;
};
Stats interior_stats(const cv::Mat& d, double truth, double tol, int margin) {
  std::vector<double> errs;
  long total = 0, within = 0;
  for (int y = margin; y < d.rows - margin; ++y)
    for (int x = margin + 32; x < d.cols - margin; ++x) {
      ++total;
      const float v = d.at<float>(y, x);
      if (!std::isfinite(v)) continue;
      errs.push_back(std::fabs(v - truth));
      within += errs.back() <= tol;
    }
  Stats s;
  s.density = static_cast<double>(errs.size()) / total;
  s.frac_within = static_cast<double>(within) / total;
  if (!errs.empty()) {
    std::nth_element(errs.begin(), errs.begin() + errs.size() / 2, errs.end());
    s.median_abs = errs[errs.size() / 2];
  }
  return s;
}

}  // namespace

TEST(Disparity, EveryMethodRecoversAnIntegerShift) {
  cv::Mat l, r;
  shifted_pair(160, 96, 13.0, 7, &l, &r);
  for (const auto& m : kMethods) {
    const cv::Mat d = ks::DisparityMatcher(options_for(m)).compute(l, r);
    const Stats s = interior_stats(d, 13.0, 0.5, 8);
    EXPECT_GT(s.frac_within, 0.95) << m.name;
    EXPECT_LT(s.median_abs, 0.15) << m.name;
  }
}

TEST(Disparity, EveryMethodRecoversASubPixelShift) {
  cv::Mat l, r;
  shifted_pair(160, 96, 9.375, 11, &l, &r);  // 75 / 8 px: exact at the 8x render resolution
  for (const auto& m : kMethods) {
    ks::DisparityOptions o = options_for(m);
    const cv::Mat d = ks::DisparityMatcher(o).compute(l, r);
    const Stats s = interior_stats(d, 9.375, 0.5, 8);
    EXPECT_GT(s.frac_within, 0.9) << m.name;
    EXPECT_LT(s.median_abs, 0.3) << m.name;  // integer-only matching would give 0.375
    o.subpixel = false;
    const Stats si = interior_stats(ks::DisparityMatcher(o).compute(l, r), 9.375, 0.5, 8);
    EXPECT_GT(si.median_abs, 0.3) << m.name << " (sub-pixel must be what improves it)";
  }
}

TEST(Disparity, HonoursMinimumDisparity) {
  cv::Mat l, r;
  shifted_pair(192, 80, 40.0, 5, &l, &r);
  ks::DisparityOptions o;
  o.min_disparity = 32;
  o.max_disparity = 64;
  for (auto method : {ks::MatchMethod::kBmSad, ks::MatchMethod::kSgm}) {
    o.method = method;
    const Stats s = interior_stats(ks::DisparityMatcher(o).compute(l, r), 40.0, 0.5, 8);
    EXPECT_GT(s.frac_within, 0.9) << ks::method_name(method);
  }
}

// Foreground square (disparity 20) over a background (disparity 5): the strip of background
// left of the square is visible in the left image only. The LR check must remove it.
TEST(Disparity, LeftRightCheckRemovesOccludedPixels) {
  const int W = 200, H = 120, x0 = 90, x1 = 150, y0 = 30, y1 = 90, dfg = 20, dbg = 5;
  const cv::Mat bg = ks::test::random_texture(W + 64, H, 3, 1.0), fg = ks::test::random_texture(W + 64, H, 4, 1.0);
  cv::Mat l(H, W, CV_8U), r(H, W, CV_8U);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const bool in_fg = y >= y0 && y < y1 && x >= x0 && x < x1;
      l.at<uint8_t>(y, x) = in_fg ? fg.at<uint8_t>(y, x + 32) : bg.at<uint8_t>(y, x + 32);
      // right(u) shows the scene point at left column u + d
      const bool r_fg = y >= y0 && y < y1 && x + dfg >= x0 && x + dfg < x1;
      r.at<uint8_t>(y, x) = r_fg ? fg.at<uint8_t>(y, x + dfg + 32) : bg.at<uint8_t>(y, x + dbg + 32);
    }
  for (auto method : {ks::MatchMethod::kBmSad, ks::MatchMethod::kSgm}) {
    ks::DisparityOptions o;
    o.method = method;
    o.max_disparity = 32;
    o.speckle_window = 0;
    o.uniqueness_ratio = 0;
    auto invalid_in_strip = [&](bool lr) {
      o.lr_check = lr;
      const cv::Mat d = ks::DisparityMatcher(o).compute(l, r);
      long n = 0, bad = 0;
      for (int y = y0 + 6; y < y1 - 6; ++y)
        for (int x = x0 - (dfg - dbg) + 2; x < x0 - 2; ++x, ++n) bad += !std::isfinite(d.at<float>(y, x));
      // Visible, well-textured background must survive the check.
      long vis = 0, vis_ok = 0;
      for (int y = 10; y < 25; ++y)
        for (int x = 60; x < 180; ++x, ++vis) vis_ok += std::fabs(d.at<float>(y, x) - dbg) < 1.0f;
      EXPECT_GT(static_cast<double>(vis_ok) / vis, 0.9) << ks::method_name(method) << " lr=" << lr;
      return static_cast<double>(bad) / n;
    };
    const double with_lr = invalid_in_strip(true), without = invalid_in_strip(false);
    EXPECT_GT(with_lr, 0.7) << ks::method_name(method);
    EXPECT_GT(with_lr, without + 0.3) << ks::method_name(method);
  }
}

TEST(Disparity, SimdEqualsScalarBitExactly) {
  // Real-looking content: noisy texture with structure; several ranges and post-processing on.
  cv::Mat l, r;
  shifted_pair(203, 77, 17.25, 21, &l, &r);
  cv::Mat noise(l.size(), CV_8U);
  cv::randu(noise, 0, 12);
  r += noise;
  for (const auto& m : kMethods) {
    // Ranges: padded AVX2 lanes (16, 48), exact multiples of 32 (64), a minimum disparity.
    for (const auto& [min_d, range] : {std::pair{0, 16}, std::pair{0, 48}, std::pair{0, 64}, std::pair{5, 48}}) {
      ks::DisparityOptions o = options_for(m);
      o.min_disparity = min_d;
      o.max_disparity = min_d + range;
      const cv::Mat fast = ks::DisparityMatcher(o).compute(l, r);
      o.force_scalar = true;
      const cv::Mat slow = ks::DisparityMatcher(o).compute(l, r);
      ASSERT_EQ(fast.size(), slow.size());
      EXPECT_EQ(0, std::memcmp(fast.data, slow.data, fast.total() * sizeof(float)))
          << m.name << " min_d " << min_d << " range " << range << " simd " << ks::DisparityMatcher(o).simd_path();
    }
  }
}

TEST(Disparity, TwoThreadBlockMatchingEqualsOneThread) {
  cv::Mat l, r;
  shifted_pair(160, 140, 11.5, 9, &l, &r);
  for (auto method : {ks::MatchMethod::kBmSad, ks::MatchMethod::kBmSsd, ks::MatchMethod::kBmNcc}) {
    ks::DisparityOptions o;
    o.method = method;
    o.max_disparity = 32;
    const cv::Mat a = ks::DisparityMatcher(o).compute(l, r);
    o.threads = 2;
    const cv::Mat b = ks::DisparityMatcher(o).compute(l, r);
    EXPECT_EQ(0, std::memcmp(a.data, b.data, a.total() * sizeof(float))) << ks::method_name(method);
  }
}

TEST(Disparity, TwoThreadSgmIsAccurate) {
  cv::Mat l, r;
  shifted_pair(160, 140, 11.0, 9, &l, &r);
  ks::DisparityOptions o;
  o.max_disparity = 32;
  o.threads = 2;
  EXPECT_GT(interior_stats(ks::DisparityMatcher(o).compute(l, r), 11.0, 0.5, 8).frac_within, 0.95);
}

TEST(Disparity, RejectsBadInputAndOptions) {
  cv::Mat l(64, 80, CV_8U, cv::Scalar(0)), r(64, 81, CV_8U, cv::Scalar(0));
  const ks::DisparityMatcher m;
  EXPECT_THROW(m.compute(l, r), kestrel::InputError);
  EXPECT_THROW(m.compute(cv::Mat(), l), kestrel::InputError);
  EXPECT_THROW(m.compute(cv::Mat(64, 80, CV_32F), l), kestrel::InputError);
  ks::DisparityOptions o;
  o.max_disparity = 40;  // range not a multiple of 16
  EXPECT_THROW(ks::DisparityMatcher{o}, std::invalid_argument);
  o = {};
  o.block_size = 8;
  EXPECT_THROW(ks::DisparityMatcher{o}, std::invalid_argument);
  o = {};
  o.p2 = 250;
  EXPECT_THROW(ks::DisparityMatcher{o}, std::invalid_argument);
  EXPECT_THROW(ks::parse_method("bm-foo"), std::invalid_argument);
}

TEST(Disparity, SpeckleFilterRemovesSmallRegionsOnly) {
  cv::Mat d(50, 50, CV_32F, cv::Scalar(10.0f));
  d(cv::Rect(5, 5, 3, 3)).setTo(30.0f);     // 9 px blob
  d(cv::Rect(20, 20, 15, 15)).setTo(40.0f);  // 225 px region
  ks::filter_speckles(&d, 50, 1.0f);
  EXPECT_TRUE(std::isnan(d.at<float>(6, 6)));
  EXPECT_EQ(d.at<float>(25, 25), 40.0f);
  EXPECT_EQ(d.at<float>(0, 0), 10.0f);
}

// ------------------------------------------------------------------ Middlebury (real data)
namespace {
struct Pair {
  const char* name;
  std::string left, right, gt, mask;
  double gt_scale;
  int max_disp;
  double sgm_bad2, bm_bad2;  // loose regression thresholds (measured values are well below)
};
}  // namespace

TEST(DisparityMiddlebury, QualityThresholds) {
  const std::string base = "../shared/data/middlebury/";
  const Pair pairs[] = {
      {"cones", base + "cones/left.tif", base + "cones/right.tif", base + "cones/disp_left_gt.tif",
       base + "cones/nonocc_left.png", 1.0, 64, 13.0, 17.0},
      {"tsukuba", base + "tsukuba/left.bmp", base + "tsukuba/right.bmp", base + "tsukuba/disp_left_gt_x16.bmp", "",
       16.0, 16, 12.0, 18.0},
  };
  for (const auto& p : pairs) {
    if (!ks::test::file_exists(p.left)) GTEST_SKIP() << "Middlebury data absent: " << p.left;
    const cv::Mat l = ks::load_gray(p.left), r = ks::load_gray(p.right);
    const cv::Mat gt = ks::load_ground_truth(p.gt, p.gt_scale);
    const cv::Mat mask = p.mask.empty() ? cv::Mat() : ks::load_gray(p.mask);
    ks::DisparityOptions o;
    o.max_disparity = p.max_disp;
    const auto sgm = ks::evaluate_disparity(ks::DisparityMatcher(o).compute(l, r), gt, mask);
    EXPECT_LT(sgm.bad2, p.sgm_bad2) << p.name;
    EXPECT_GT(sgm.density, 85.0) << p.name;
    o.method = ks::MatchMethod::kBmSad;
    const auto bm = ks::evaluate_disparity(ks::DisparityMatcher(o).compute(l, r), gt, mask);
    EXPECT_LT(bm.bad2, p.bm_bad2) << p.name;
  }
}
