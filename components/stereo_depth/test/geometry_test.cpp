#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <limits>

#include "kestrel/common/error.h"
#include "kestrel/stereo_depth/calibration.h"
#include "kestrel/stereo_depth/image_io.h"
#include "kestrel/stereo_depth/point_cloud.h"
#include "kestrel/stereo_depth/rectifier.h"
#include "kestrel/stereo_depth/stereo_depth.h"
#include "test_util.h"

namespace ks = kestrel::stereo;

namespace {

kestrel::StereoCalibration rectified_calib() {
  kestrel::StereoCalibration c;
  c.width = 320;
  c.height = 240;
  c.fx = 400;
  c.fy = 410;
  c.cx = 160.5;
  c.cy = 118.0;
  c.baseline_m = 0.12;
  c.rectified = true;
  return c;
}

// Disparity image of the plane n . X = c seen by the rectified camera.
cv::Mat plane_disparity(const kestrel::StereoCalibration& k, const cv::Vec3d& n, double c) {
  cv::Mat d(k.height, k.width, CV_32F);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const cv::Vec3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
      const double z = c / n.dot(ray);
      d.at<float>(v, u) = z > 0 ? static_cast<float>(k.fx * k.baseline_m / z) : std::numeric_limits<float>::quiet_NaN();
    }
  return d;
}

double median_abs_dy(const cv::Mat& l, const cv::Mat& r) {
  auto orb = cv::ORB::create(1500);
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  orb->detectAndCompute(l, cv::noArray(), kl, dl);
  orb->detectAndCompute(r, cv::noArray(), kr, dr);
  cv::BFMatcher bf(cv::NORM_HAMMING, true);
  std::vector<cv::DMatch> m;
  bf.match(dl, dr, m);
  std::vector<double> dy;
  for (const auto& mm : m) {
    if (mm.distance > 40) continue;
    const auto& a = kl[mm.queryIdx].pt;
    const auto& b = kr[mm.trainIdx].pt;
    if (a.x - b.x < -2) continue;  // right view must see the point at smaller x
    dy.push_back(std::fabs(a.y - b.y));
  }
  if (dy.size() < 20) return 1e9;
  std::nth_element(dy.begin(), dy.begin() + dy.size() / 2, dy.end());
  return dy[dy.size() / 2];
}

}  // namespace

TEST(PointCloud, TriangulatesAKnownTiltedPlane) {
  const auto k = rectified_calib();
  const cv::Vec3d n = cv::normalize(cv::Vec3d(0.2, -0.3, 1.0));
  const double c = 2.0;
  ks::PointCloudOptions o;
  o.max_range_m = 100;
  o.free_ray_stride = 0;
  const auto cloud = ks::disparity_to_cloud(plane_disparity(k, n, c), k, o);
  ASSERT_EQ(cloud.points.size(), static_cast<size_t>(k.width * k.height));
  for (const auto& p : cloud.points) ASSERT_NEAR(n.dot(cv::Vec3d(p.x, p.y, p.z)), c, 1e-4);
  // Pixel (cx, cy) lies on the optical axis: x = y = 0 (frame: z forward, x right, y down).
  const cv::Mat d = plane_disparity(k, cv::Vec3d(0, 0, 1), 3.0);
  const auto front = ks::disparity_to_cloud(d, k, o);
  const auto& p0 = front.points[0];  // pixel (0, 0): left and above the centre
  EXPECT_LT(p0.x, 0);
  EXPECT_LT(p0.y, 0);
  EXPECT_NEAR(p0.z, 3.0, 1e-5);
  EXPECT_NEAR(p0.x, (0 - k.cx) * 3.0 / k.fx, 1e-5);
  EXPECT_NEAR(p0.y, (0 - k.cy) * 3.0 / k.fy, 1e-5);
}

TEST(PointCloud, RangeLimitAndFreeRays) {
  const auto k = rectified_calib();
  cv::Mat d(k.height, k.width, CV_32F, cv::Scalar(k.fx * k.baseline_m / 5.0));  // 5 m
  d(cv::Rect(0, 0, k.width / 2, k.height)).setTo(k.fx * k.baseline_m / 9.0);     // 9 m: beyond 7 m
  d(cv::Rect(0, 0, 16, 16)).setTo(std::numeric_limits<float>::quiet_NaN());
  ks::PointCloudOptions o;  // default max range 7 m
  o.free_ray_stride = 4;
  const auto cloud = ks::disparity_to_cloud(d, k, o);
  EXPECT_EQ(cloud.points.size(), static_cast<size_t>(k.width / 2 * k.height));
  for (const auto& p : cloud.points) EXPECT_NEAR(p.z, 5.0, 1e-4);
  // Every sampled pixel of the left half (far or invalid) yields one free ray, given as the end of
  // the free space along the pixel ray.
  EXPECT_EQ(cloud.free_rays.size(), static_cast<size_t>((k.width / 2 / 4) * (k.height / 4)));
  const double fb = k.fx * k.baseline_m;
  size_t far = 0, full = 0, limited = 0;
  for (const auto& r : cloud.free_rays) {
    EXPECT_LT(r.x, 0.05);  // left half of the image
    const double norm = std::sqrt(r.x * r.x + r.y * r.y + r.z * r.z);
    const int u = static_cast<int>(std::lround(r.x / r.z * k.fx + k.cx));
    const int v = static_cast<int>(std::lround(r.y / r.z * k.fy + k.cy));
    if (u >= 16 || v >= 16) {  // measured at 9 m: free up to the measurement
      EXPECT_NEAR(r.z, 9.0, 1e-4) << u << "," << v;
      ++far;
    } else if (u <= 16 - 1 - o.free_ray_window_px && v <= 16 - 1 - o.free_ray_window_px) {
      // The whole window is invalid: nothing is known closer than the stereo range.
      EXPECT_NEAR(norm, 7.0, 1e-5) << u << "," << v;
      ++full;
    } else {  // invalid, but 9 m matches nearby: free up to just in front of them
      EXPECT_NEAR(r.z, fb / (fb / 9.0 + o.free_ray_margin_px) - o.free_ray_margin_m, 1e-4) << u << "," << v;
      ++limited;
    }
  }
  EXPECT_EQ(full, 4u);  // pixels 0 and 4 of rows 0 and 4 (window 8 px)
  EXPECT_EQ(limited, 16u - full);
  EXPECT_GT(far, 0u);
  o.max_range_m = 10;
  EXPECT_EQ(ks::disparity_to_cloud(d, k, o).points.size(), static_cast<size_t>(k.width * k.height - 256));
}

TEST(PointCloud, NoReturnRaysStopInFrontOfTheNearestNeighbouringSurface) {
  const auto k = rectified_calib();
  const double fb = k.fx * k.baseline_m;
  cv::Mat d(k.height, k.width, CV_32F, cv::Scalar(fb / 5.0));  // a textured wall at 5 m
  d.at<float>(40, 40) = std::numeric_limits<float>::quiet_NaN();  // one failed match (LR check)
  d(cv::Rect(100, 100, 60, 60)).setTo(0.0f);                        // a textureless patch
  d.at<float>(100, 120) = fb / 3.0f;                                // a closer match on its edge
  ks::PointCloudOptions o;
  o.free_ray_stride = 4;
  o.free_ray_window_px = 8;
  auto ray_at = [&](const ks::PointCloud& c, int u, int v) -> const ks::PointXYZ* {
    for (const auto& r : c.free_rays)
      if (std::lround(r.x / r.z * k.fx + k.cx) == u && std::lround(r.y / r.z * k.fy + k.cy) == v) return &r;
    return nullptr;
  };
  auto norm = [](const ks::PointXYZ& r) { return std::sqrt(r.x * r.x + r.y * r.y + r.z * r.z); };
  const auto cloud = ks::disparity_to_cloud(d, k, o);
  // The isolated failure says nothing about free space behind the wall: its ray ends in front of it.
  const ks::PointXYZ* isolated = ray_at(cloud, 40, 40);
  ASSERT_NE(isolated, nullptr);
  EXPECT_NEAR(isolated->z, fb / (fb / 5.0 + 1.0) - 0.1, 1e-4);
  EXPECT_LT(isolated->z, 5.0 - 0.1);
  // Inside the patch, beyond the window from any match: free up to the stereo range.
  const ks::PointXYZ* inner = ray_at(cloud, 128, 132);
  ASSERT_NE(inner, nullptr);
  EXPECT_NEAR(norm(*inner), o.max_range_m, 1e-5);
  // Near the patch's edge the nearest neighbour (3 m) bounds the ray, not the farther wall.
  const ks::PointXYZ* edge = ray_at(cloud, 120, 104);
  ASSERT_NE(edge, nullptr);
  EXPECT_NEAR(edge->z, fb / (fb / 3.0 + 1.0) - 0.1, 1e-4);
  // Window 0: the old model, every invalid pixel free to max range.
  o.free_ray_window_px = 0;
  const auto unlimited = ks::disparity_to_cloud(d, k, o);
  ASSERT_NE(ray_at(unlimited, 40, 40), nullptr);
  EXPECT_NEAR(norm(*ray_at(unlimited, 40, 40)), o.max_range_m, 1e-5);
  EXPECT_EQ(unlimited.free_rays.size(), cloud.free_rays.size());
  // A neighbour closer than the margins leaves no free space: no ray.
  cv::Mat near(k.height, k.width, CV_32F, cv::Scalar(fb / 0.12));
  near.at<float>(40, 40) = std::numeric_limits<float>::quiet_NaN();
  o.free_ray_window_px = 8;
  EXPECT_EQ(ray_at(ks::disparity_to_cloud(near, k, o), 40, 40), nullptr);
  o.free_ray_margin_m = -1.0;
  EXPECT_THROW(ks::disparity_to_cloud(d, k, o), std::invalid_argument);
}

TEST(PointCloud, BorderBandRaysAreBoundedBySurfacesRightOfTheBand) {
  // Left of the matcher's search range (u < 64) close surfaces cannot be matched: a wall at 1 m
  // (disparity 48 px) is invalid in columns u < 48 only because of the image border.
  const auto k = rectified_calib();
  const double fb = k.fx * k.baseline_m;
  cv::Mat d(k.height, k.width, CV_32F, cv::Scalar(fb / 1.0));
  d(cv::Rect(0, 0, 48, k.height)).setTo(std::numeric_limits<float>::quiet_NaN());
  ks::PointCloudOptions o;
  o.free_ray_stride = 4;
  o.free_ray_window_px = 8;
  o.search_max_disparity = 64;
  const auto cloud = ks::disparity_to_cloud(d, k, o);
  ASSERT_EQ(cloud.free_rays.size(), static_cast<size_t>((48 / 4) * (k.height / 4)));
  for (const auto& r : cloud.free_rays) EXPECT_NEAR(r.z, fb / (fb / 1.0 + 1.0) - 0.1, 1e-4);  // never through the wall
  // Without the search range the window (8 px) only reaches the wall from u >= 40.
  o.search_max_disparity = 0;
  size_t full = 0;
  for (const auto& r : ks::disparity_to_cloud(d, k, o).free_rays)
    full += std::sqrt(r.x * r.x + r.y * r.y + r.z * r.z) > 6.99;
  EXPECT_EQ(full, static_cast<size_t>((40 / 4) * (k.height / 4)));
}

TEST(PointCloud, VoxelDownsampling) {
  const auto k = rectified_calib();
  const cv::Mat d = plane_disparity(k, cv::Vec3d(0, 0, 1), 2.0);
  ks::PointCloudOptions o;
  o.voxel_size_m = 0.1;
  const auto full = ks::disparity_to_cloud(d, k, {});
  const auto vox = ks::disparity_to_cloud(d, k, o);
  EXPECT_LT(vox.points.size(), full.points.size() / 20);
  EXPECT_GT(vox.points.size(), 50u);
  for (const auto& p : vox.points) EXPECT_NEAR(p.z, 2.0, 1e-4);
}

TEST(StereoDepth, PipelineOnSyntheticPlane) {
  auto k = rectified_calib();
  cv::Mat l, r;
  ks::test::shifted_pair(k.width, k.height, 16.0, 5, &l, &r);  // z = fx B / 16 = 3 m
  ks::StereoDepthOptions o;
  o.disparity.max_disparity = 32;
  const ks::StereoDepth depth(k, o);
  const auto out = depth.process(l, r);
  ASSERT_GT(out.cloud.points.size(), static_cast<size_t>(0.8 * k.width * k.height));
  std::vector<float> z;
  for (const auto& p : out.cloud.points) z.push_back(p.z);
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  EXPECT_NEAR(z[z.size() / 2], 3.0, 0.02);
  EXPECT_GT(out.timings.disparity_ms, 0.0);
  EXPECT_THROW(depth.process(l(cv::Rect(0, 0, 100, 100)), r(cv::Rect(0, 0, 100, 100))), std::invalid_argument);
}

TEST(Calibration, WrongMatrixSizesAndMissingRawAreInputErrors) {
  const std::string good =
      "width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\nbaseline: 0.1\nrectified: false\n";
  const std::string cams =
      "left: {K: [500, 0, 320, 0, 500, 240, 0, 0, 1], D: [0, 0, 0, 0]}\n"
      "right: {K: [500, 0, 320, 0, 500, 240, 0, 0, 1], D: [0, 0, 0, 0]}\n"
      "R_left_to_right: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nT_left_to_right: [-0.1, 0, 0]\n";
  EXPECT_NO_THROW(ks::Rectifier(kestrel::StereoCalibration::parse(good + cams, "good.yaml")));
  const std::string bad_k = "left: {K: [500, 0, 320, 0, 500, 240, 0, 0], D: [0, 0, 0, 0]}\n" + cams.substr(cams.find("right"));
  EXPECT_THROW(kestrel::StereoCalibration::parse(good + bad_k, "bad_k.yaml"), kestrel::InputError);
  std::string bad_t = good + cams;
  bad_t.replace(bad_t.find("[-0.1, 0, 0]"), 12, "[-0.1, 0]");
  EXPECT_THROW(kestrel::StereoCalibration::parse(bad_t, "bad_t.yaml"), kestrel::InputError);
  kestrel::StereoCalibration raw = kestrel::StereoCalibration::parse(good + cams, "good.yaml");
  raw.has_raw = false;
  EXPECT_THROW(ks::Rectifier{raw}, kestrel::InputError);
  raw = kestrel::StereoCalibration::parse(good + cams, "good.yaml");
  raw.left.K[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ks::Rectifier{raw}, kestrel::InputError);
}

TEST(Rectifier, IdentityWhenAlreadyRectified) {
  const auto k = rectified_calib();
  const ks::Rectifier rect(k);
  EXPECT_TRUE(rect.is_identity());
  cv::Mat l(k.height, k.width, CV_8U, cv::Scalar(7)), r = l.clone(), lo, ro;
  rect.rectify(l, r, &lo, &ro);
  EXPECT_EQ(lo.data, l.data);  // no copy
  EXPECT_THROW(rect.rectify(l(cv::Rect(0, 0, 10, 10)), r, &lo, &ro), std::invalid_argument);
}

// Real chessboard pairs: calibrate, then the rectified pairs must be row-aligned.
TEST(Calibration, RealChessboardPairsCalibrateAndRectifyRowAligned) {
  const std::string dir = "../shared/data/opencv-stereo-calib/";
  if (!ks::test::file_exists(dir + "left01.jpg")) GTEST_SKIP() << "calibration data absent: " << dir;
  const auto left = ks::glob_sorted(dir + "left*.jpg"), right = ks::glob_sorted(dir + "right*.jpg");
  ASSERT_EQ(left.size(), 13u);
  ks::ChessboardCalibrationOptions o;  // 9x6, 25 mm
  const auto res = ks::calibrate_stereo(left, right, o);
  EXPECT_GE(res.used_pairs.size(), 10u);
  EXPECT_LT(res.rms_px, 1.0);
  EXPECT_LT(res.epipolar_error_px, 0.5);
  const auto& c = res.calibration;
  EXPECT_TRUE(c.has_raw);
  EXPECT_FALSE(c.rectified);
  EXPECT_GT(c.baseline_m, 0.0);
  // Round trip through YAML, then rectify real pairs and measure feature row alignment.
  const auto loaded = kestrel::StereoCalibration::parse(c.to_yaml(), "calib.yaml");
  const ks::Rectifier rect(loaded);
  EXPECT_FALSE(rect.is_identity());
  EXPECT_NEAR(rect.rectified_calibration().baseline_m, c.baseline_m, 1e-9);
  // Chessboard corners re-detected in the rectified images (ORB cannot match the repetitive
  // board reliably): the i-th corner must lie on the same row in both views.
  std::vector<double> dy;
  for (size_t i = 0; i < left.size(); ++i) {
    cv::Mat lr, rr;
    rect.rectify(ks::load_gray(left[i]), ks::load_gray(right[i]), &lr, &rr);
    std::vector<cv::Point2f> cl, cr;
    if (!cv::findChessboardCorners(lr, cv::Size(9, 6), cl) || !cv::findChessboardCorners(rr, cv::Size(9, 6), cr))
      continue;
    const cv::TermCriteria tc(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01);
    cv::cornerSubPix(lr, cl, cv::Size(11, 11), cv::Size(-1, -1), tc);
    cv::cornerSubPix(rr, cr, cv::Size(11, 11), cv::Size(-1, -1), tc);
    for (size_t j = 0; j < cl.size(); ++j) dy.push_back(std::fabs(cl[j].y - cr[j].y));
  }
  ASSERT_GT(dy.size(), 54u * 8);
  std::nth_element(dy.begin(), dy.begin() + dy.size() / 2, dy.end());
  EXPECT_LT(dy[dy.size() / 2], 0.5);
}

TEST(Calibration, RejectsPairsWithoutBoardAndNamesThem) {
  const std::string dir = "../shared/data/opencv-stereo-calib/";
  const std::string other = "../shared/data/middlebury/tsukuba/left.bmp";
  if (!ks::test::file_exists(dir + "left01.jpg") || !ks::test::file_exists(other)) GTEST_SKIP() << "data absent";
  std::vector<std::string> l = {dir + "left01.jpg", dir + "left02.jpg", dir + "left03.jpg", dir + "left04.jpg"};
  std::vector<std::string> r = {dir + "right01.jpg", dir + "right02.jpg", dir + "right03.jpg", dir + "right04.jpg"};
  // A blank image of the same size: no board.
  const std::string blank = ::testing::TempDir() + "/kestrel_blank_" + std::to_string(::getpid()) + ".png";
  cv::imwrite(blank, cv::Mat(480, 640, CV_8U, cv::Scalar(128)));
  l.push_back(blank);
  r.push_back(dir + "right05.jpg");
  const auto res = ks::calibrate_stereo(l, r, {});
  ASSERT_EQ(res.rejected_pairs.size(), 1u);
  EXPECT_NE(res.rejected_pairs[0].find(blank), std::string::npos);
  EXPECT_THROW(ks::calibrate_stereo({other}, {dir + "right01.jpg"}, {}), kestrel::InputError);
  std::remove(blank.c_str());
}
