// SURF: repeatability under a known homography on real images, descriptor behaviour,
// options and bad input.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <map>

#include "kestrel/common/error.h"
#include "kestrel/features/features.h"
#include "kestrel/features/matching.h"
#include "kestrel/features/surf.h"
#include "test_data.h"

namespace kf = kestrel::features;
using kf::test::have;
using kf::test::kData;

namespace {

cv::Mat load_gray(const std::string& rel, int max_width = 0) {
  cv::Mat img = cv::imread(kData + rel, cv::IMREAD_GRAYSCALE);
  if (!img.empty() && max_width > 0 && img.cols > max_width)
    cv::resize(img, img, cv::Size(), double(max_width) / img.cols, double(max_width) / img.cols, cv::INTER_AREA);
  return img;
}

/// Similarity about the image centre: rotate by `deg` and scale by `scale`.
cv::Matx33d similarity(const cv::Size& size, double deg, double scale) {
  const cv::Mat A = cv::getRotationMatrix2D(cv::Point2f(size.width / 2.f, size.height / 2.f), deg, scale);
  return cv::Matx33d(A.at<double>(0, 0), A.at<double>(0, 1), A.at<double>(0, 2), A.at<double>(1, 0),
                     A.at<double>(1, 1), A.at<double>(1, 2), 0, 0, 1);
}

cv::Point2f apply(const cv::Matx33d& H, const cv::Point2f& p) {
  const cv::Vec3d q = H * cv::Vec3d(p.x, p.y, 1);
  return cv::Point2f(float(q[0] / q[2]), float(q[1] / q[2]));
}

struct Repeatability {
  int visible1 = 0, visible2 = 0, repeated = 0;
  double rate() const { return repeated / double(std::max(1, std::min(visible1, visible2))); }
};

/// Repeatability: keypoint i of the reference image 1 is repeated when a keypoint of image 2,
/// mapped back into image 1 by the known H^-1, lies within `tol_px` (reference-image pixels)
/// of it and their regions overlap (scales agree within a factor 1.4 after the known scale
/// change). Only keypoints whose whole detector region (radius ~ filter size) lies inside
/// both images count. A keypoint of image 2 is used at most once. The stricter number in
/// image-2 pixels is printed for information.
Repeatability repeatability(const std::vector<cv::KeyPoint>& k1, const std::vector<cv::KeyPoint>& k2,
                            const cv::Matx33d& H, double scale, const cv::Size& s1, const cv::Size& s2,
                            double tol_px) {
  const cv::Matx33d Hinv = H.inv();
  auto inside = [](const cv::Point2f& p, const cv::Size& s, float margin) {
    return p.x >= margin && p.y >= margin && p.x < s.width - margin && p.y < s.height - margin;
  };
  Repeatability r;
  std::vector<cv::KeyPoint> v2;  // image-2 keypoints, positions mapped into image 1
  for (const auto& k : k2) {
    const cv::Point2f p = apply(Hinv, k.pt);
    if (inside(p, s1, std::max(15.f, float(k.size / scale))) && inside(k.pt, s2, std::max(15.f, k.size))) {
      cv::KeyPoint m = k;
      m.pt = p;
      v2.push_back(m);
    }
  }
  r.visible2 = int(v2.size());
  std::vector<bool> used(v2.size(), false);
  for (const auto& k : k1) {
    if (!inside(apply(H, k.pt), s2, std::max(15.f, float(k.size * scale))) || !inside(k.pt, s1, std::max(15.f, k.size)))
      continue;
    ++r.visible1;
    int best = -1;
    double best_d = tol_px;
    for (size_t j = 0; j < v2.size(); ++j) {
      if (used[j]) continue;
      const double d = std::hypot(v2[j].pt.x - k.pt.x, v2[j].pt.y - k.pt.y);
      const double sr = v2[j].size / (k.size * scale);
      if (d <= best_d && sr > 1 / 1.4 && sr < 1.4) {
        best_d = d;
        best = int(j);
      }
    }
    if (best >= 0) {
      used[best] = true;
      ++r.repeated;
    }
  }
  return r;
}

Repeatability run_repeatability(const cv::Mat& img, double deg, double scale, int* matched = nullptr) {
  const cv::Matx33d H = similarity(img.size(), deg, scale);
  cv::Mat warped;
  cv::warpPerspective(img, warped, cv::Mat(H), img.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  kf::Surf surf;
  std::vector<cv::KeyPoint> k1, k2;
  cv::Mat d1, d2;
  surf.detect_and_compute(img, k1, d1);
  surf.detect_and_compute(warped, k2, d2);
  if (matched) {
    // Descriptor matches that agree with the homography (rotation invariance of the descriptor).
    kf::FeatureSet a{k1, d1, false}, b{k2, d2, false};
    kf::MatchOptions mo;
    mo.ratio = 0.8;
    int good = 0;
    for (const auto& m : kf::match_brute_force(a, b, mo)) {
      const cv::Point2f q = apply(H, k1[m.query].pt);
      if (std::hypot(q.x - k2[m.train].pt.x, q.y - k2[m.train].pt.y) < 3.0) ++good;
    }
    *matched = good;
  }
  const Repeatability strict = repeatability(k1, k2, H, scale, img.size(), warped.size(), 2.5 / scale);
  std::printf("  (within 2.5 px measured in the warped image: %.1f %%)\n", 100 * strict.rate());
  return repeatability(k1, k2, H, scale, img.size(), warped.size(), 2.5);
}

}  // namespace

TEST(Surf, RepeatabilityRotation30Scale15OnRealImages) {
  const std::vector<std::string> images = {"opencv-aloe/aloeL.jpg", "middlebury/cones/left.tif",
                                           "euroc-V1_01-micro/mav0/cam0/data/1403715273262142976.png"};
  int tested = 0;
  for (const auto& rel : images) {
    if (!have(rel)) continue;
    const cv::Mat img = load_gray(rel, 700);
    ASSERT_FALSE(img.empty()) << rel;
    int matched = 0;
    const Repeatability r = run_repeatability(img, 30.0, 1.5, &matched);
    std::printf("%s: visible %d/%d repeated %d -> %.1f %%, homography-consistent descriptor matches %d\n",
                rel.c_str(), r.visible1, r.visible2, r.repeated, 100 * r.rate(), matched);
    EXPECT_GT(r.visible1, 100) << rel;
    EXPECT_GE(r.rate(), 0.60) << rel;
    EXPECT_GT(matched, r.repeated / 4) << rel << ": descriptors should be rotation invariant";
    ++tested;
  }
  if (tested == 0) GTEST_SKIP() << "no real images under " << kData;
}

TEST(Surf, RepeatabilityFailsOnUnrelatedWarpSoTheMetricCanFail) {
  if (!have("middlebury/cones/left.tif")) GTEST_SKIP() << "cones missing";
  const cv::Mat img = load_gray("middlebury/cones/left.tif");
  // Compare against a wrong homography (claimed 1.5x/30 deg, actually 2.2x/75 deg).
  const cv::Matx33d H = similarity(img.size(), 75.0, 2.2);
  cv::Mat warped;
  cv::warpPerspective(img, warped, cv::Mat(H), img.size());
  kf::Surf surf;
  const auto k1 = surf.detect(img), k2 = surf.detect(warped);
  const auto r = repeatability(k1, k2, similarity(img.size(), 30.0, 1.5), 1.5, img.size(), img.size(), 2.5);
  EXPECT_LT(r.rate(), 0.2);
}

TEST(Surf, DetectsBlobAtKnownScaleAndPosition) {
  // A dark Gaussian blob of sigma 4 px on a bright background: one dominant detection near
  // the centre whose scale s = size * 1.2 / 9 is of the order of the blob sigma.
  cv::Mat img(200, 200, CV_8UC1);
  for (int y = 0; y < 200; ++y)
    for (int x = 0; x < 200; ++x) {
      const double r2 = (x - 100.3) * (x - 100.3) + (y - 97.6) * (y - 97.6);
      img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(220 - 180 * std::exp(-r2 / (2 * 16.0)));
    }
  kf::Surf surf;
  auto kps = surf.detect(img);
  ASSERT_FALSE(kps.empty());
  auto best = *std::max_element(kps.begin(), kps.end(), [](auto& a, auto& b) { return a.response < b.response; });
  EXPECT_NEAR(best.pt.x, 100.3, 1.5);
  EXPECT_NEAR(best.pt.y, 97.6, 1.5);
  const double s = best.size * 1.2 / 9.0;
  EXPECT_GT(s, 2.0);
  EXPECT_LT(s, 8.0);
  EXPECT_EQ(best.class_id, 1) << "dark blob -> positive Laplacian";
}

TEST(Surf, ExtendedUprightAndThreadsAgree) {
  if (!have("middlebury/cones/left.tif")) GTEST_SKIP() << "cones missing";
  const cv::Mat img = load_gray("middlebury/cones/left.tif");
  kf::SurfOptions o;
  kf::Surf one(o);
  o.threads = 2;
  kf::Surf two(o);
  std::vector<cv::KeyPoint> k1, k2;
  cv::Mat d1, d2;
  one.detect_and_compute(img, k1, d1);
  two.detect_and_compute(img, k2, d2);
  ASSERT_EQ(k1.size(), k2.size());
  EXPECT_EQ(cv::norm(d1, d2, cv::NORM_INF), 0.0);
  EXPECT_EQ(d1.cols, 64);
  for (int i = 0; i < d1.rows; ++i) EXPECT_NEAR(cv::norm(d1.row(i)), 1.0, 1e-4);

  kf::SurfOptions e;
  e.extended = true;
  e.upright = true;
  kf::Surf ext(e);
  std::vector<cv::KeyPoint> k3;
  cv::Mat d3;
  ext.detect_and_compute(img, k3, d3);
  EXPECT_EQ(d3.cols, 128);
  for (const auto& k : k3) EXPECT_EQ(k.angle, 0.f);
}

TEST(Surf, SimdResponsesEqualTheScalarReference) {
  if (!have("middlebury/cones/left.tif")) GTEST_SKIP() << "cones missing";
  const cv::Mat img = load_gray("middlebury/cones/left.tif");
  std::printf("SURF response kernel: %s\n", kf::surf_simd_path().c_str());
  for (const bool upright : {false, true}) {
    for (const bool extended : {false, true}) {
      kf::SurfOptions o;
      o.upright = upright;
      o.extended = extended;
      kf::Surf surf(o);
      std::vector<cv::KeyPoint> ks, kv;
      cv::Mat ds, dv;
      kf::set_surf_simd_enabled(false);
      surf.detect_and_compute(img, ks, ds);
      kf::set_surf_simd_enabled(true);
      surf.detect_and_compute(img, kv, dv);
      ASSERT_GT(ks.size(), 100u);
      ASSERT_EQ(ks.size(), kv.size()) << "upright " << upright << " extended " << extended;
      for (size_t i = 0; i < ks.size(); ++i) {
        EXPECT_EQ(ks[i].pt, kv[i].pt);
        EXPECT_EQ(ks[i].size, kv[i].size);
        EXPECT_EQ(ks[i].response, kv[i].response);
        EXPECT_EQ(ks[i].class_id, kv[i].class_id);
      }
      EXPECT_EQ(cv::norm(ds, dv, cv::NORM_INF), 0.0);
    }
  }
}

TEST(Surf, ThresholdAndMaxFeaturesControlCount) {
  if (!have("middlebury/cones/left.tif")) GTEST_SKIP() << "cones missing";
  const cv::Mat img = load_gray("middlebury/cones/left.tif");
  kf::SurfOptions lo, hi;
  lo.hessian_threshold = 0.0001;
  hi.hessian_threshold = 0.002;
  const auto nlo = kf::Surf(lo).detect(img).size(), nhi = kf::Surf(hi).detect(img).size();
  EXPECT_GT(nlo, nhi);
  lo.max_features = 50;
  EXPECT_EQ(kf::Surf(lo).detect(img).size(), 50u);
}

TEST(Surf, BadInputThrowsInputError) {
  kf::Surf surf;
  EXPECT_THROW(surf.detect(cv::Mat()), kestrel::InputError);
  EXPECT_THROW(surf.detect(cv::Mat(10, 10, CV_32F, cv::Scalar(0))), kestrel::InputError);
  EXPECT_THROW(kf::Surf(kf::SurfOptions{-1.0}), std::invalid_argument);
  std::vector<cv::KeyPoint> bad = {cv::KeyPoint(NAN, 3, 9)};
  cv::Mat d;
  EXPECT_THROW(surf.compute(cv::Mat(50, 50, CV_8UC1, cv::Scalar(9)), bad, d), kestrel::InputError);
  // Flat and tiny images: no crash, no features.
  EXPECT_TRUE(surf.detect(cv::Mat(480, 640, CV_8UC1, cv::Scalar(128))).empty());
  EXPECT_TRUE(surf.detect(cv::Mat(5, 7, CV_8UC1, cv::Scalar(3))).empty());
}

TEST(FeatureExtractor, AllMethodsRunOnARealImage) {
  if (!have("middlebury/cones/left.tif")) GTEST_SKIP() << "cones missing";
  const cv::Mat img = load_gray("middlebury/cones/left.tif");
  for (const auto& m : kf::known_methods()) {
    kf::FeatureOptions o;
    o.method = m;
    o.max_features = 500;
    kf::FeatureExtractor ex(o);
    const auto fs = ex.process(img);
    EXPECT_GT(fs.size(), 50u) << m;
    EXPECT_LE(fs.size(), 500u) << m;
    EXPECT_EQ(int(fs.size()), fs.descriptors.rows) << m;
    EXPECT_EQ(fs.binary, fs.descriptors.type() == CV_8U) << m;
  }
  kf::FeatureOptions bad;
  bad.method = "harris-freak";
  EXPECT_THROW(kf::FeatureExtractor{bad}, std::invalid_argument);
}

TEST(FeatureExtractor, BucketingSpreadsFeatures) {
  if (!have("middlebury/cones/left.tif")) GTEST_SKIP() << "cones missing";
  const cv::Mat img = load_gray("middlebury/cones/left.tif");
  kf::FeatureOptions o;
  o.max_features = 0;
  o.bucketing = {50, 5};
  const auto fs = kf::FeatureExtractor(o).process(img);
  std::map<std::pair<int, int>, int> cells;
  for (const auto& k : fs.keypoints) ++cells[{int(k.pt.x) / 50, int(k.pt.y) / 50}];
  ASSERT_FALSE(cells.empty());
  for (const auto& [cell, n] : cells) EXPECT_LE(n, 5);
  EXPECT_GT(cells.size(), 40u);
}
