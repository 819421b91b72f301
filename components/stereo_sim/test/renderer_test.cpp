#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "kestrel/common/error.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/world.h"

using namespace kestrel::sim;
using kestrel::StereoCalibration;
using Eigen::Vector3d;

namespace {

// Camera at the origin, 1.5 m up, looking along +x. A wall at x = 8 (facing the camera),
// a sphere in front of it and the ground plane.
const char* kScene = R"(name: scene
seed: 11
ground: {height: 0.0, material: grass}
objects:
  - {type: wall, name: wall, center: [8.0, 0.0, 3.0], size: [0.5, 30.0, 6.0], material: bricks}
  - {type: sphere, name: ball, center: [5.0, -1.0, 1.6], radius: 0.8, material: concrete}
)";

Eigen::Isometry3d camera_pose() { return pose_from_xyz_ypr(Vector3d(0, 0, 1.5), 0.0); }

}  // namespace

TEST(Renderer, DepthMatchesAnalyticRayDistanceBelowOneMillimetre) {
  const World world = World::parse(kScene, "scene.yaml");
  const StereoCalibration calib = default_sim_calibration();
  StereoRenderer renderer(world, calib);
  const StereoFrame f = renderer.render(camera_pose());
  ASSERT_EQ(f.depth.type(), CV_32FC1);
  const Vector3d c(5.0, -1.0, 1.6), o(0, 0, 1.5);
  int wall = 0, ball = 0, ground = 0;
  double worst = 0.0;
  for (int v = 0; v < calib.height; ++v)
    for (int u = 0; u < calib.width; ++u) {
      // Independent analytic model: body ray (1, -(u-cx)/fx, -(v-cy)/fy) has depth = x.
      const Vector3d d(1.0, -(u - calib.cx) / calib.fx, -(v - calib.cy) / calib.fy);
      double expect = 7.75 - o.x();  // wall front face at x = 7.75
      if (o.z() + expect * d.z() > 6.0) expect = INFINITY;  // over the wall: sky
      if (d.z() < 0) expect = std::min(expect, -o.z() / d.z());
      const Vector3d oc = o - c;
      const double a = d.squaredNorm(), b = 2 * oc.dot(d), cc = oc.squaredNorm() - 0.64;
      const double disc = b * b - 4 * a * cc;
      bool on_ball = false;
      if (disc >= 0) {
        const double t = (-b - std::sqrt(disc)) / (2 * a);
        if (t > 0 && t < expect) {
          expect = t;
          on_ball = true;
        }
      }
      const double got = f.depth.at<float>(v, u);
      if (std::isinf(expect)) {
        EXPECT_TRUE(std::isinf(got)) << u << "," << v;
        continue;
      }
      // Skip pixels whose ray grazes a silhouette (within 1e-4 of the decision boundary).
      if (std::abs(disc) < 1e-4) continue;
      worst = std::max(worst, std::abs(got - expect));
      (on_ball ? ball : (d.z() < 0 && -o.z() / d.z() < 6.25 ? ground : wall))++;
    }
  EXPECT_LT(worst, 1e-3);
  EXPECT_GT(wall, 10000);
  EXPECT_GT(ball, 1000);
  EXPECT_GT(ground, 10000);
}

TEST(Renderer, ProjectionIsRectifiedStereo) {
  const World world = World::parse(kScene, "scene.yaml");
  const StereoCalibration calib = default_sim_calibration();
  StereoRenderer renderer(world, calib);
  const Eigen::Isometry3d T = pose_from_xyz_ypr(Vector3d(1, 2, 1.5), 0.4, 0.1, -0.05);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int i = 0; i < 200; ++i) {
    const Vector3d p = T * Vector3d(4 + 3 * U(rng), 2 * U(rng), U(rng));
    Eigen::Vector2d l, r;
    double z;
    ASSERT_TRUE(renderer.project(T, p, &l, &r, &z));
    EXPECT_DOUBLE_EQ(r.y(), l.y());
    EXPECT_NEAR(l.x() - r.x(), calib.fx * calib.baseline_m / z, 1e-9);
    // The left pixel ray passes through the point at parameter = depth.
    Vector3d o, d;
    renderer.pixel_ray(T, l.x(), l.y(), &o, &d);
    EXPECT_NEAR((o + z * d - p).norm(), 0.0, 1e-9);
  }
  EXPECT_FALSE(renderer.project(T, T * Vector3d(-2, 0, 0), nullptr, nullptr, nullptr));
}

TEST(Renderer, TexturedPatchShiftsByExactDisparity) {
  // A fronto-parallel textured wall at depth Z = fx*B/20 appears 20 px to the left in the
  // right image: right(u - 20, v) == left(u, v) for every pixel on the wall.
  const StereoCalibration calib = default_sim_calibration();
  const double Z = calib.fx * calib.baseline_m / 20.0;
  const std::string yaml = "name: patch\nground: {enabled: false}\nobjects:\n"
                           "  - {type: wall, center: [" + std::to_string(Z + 0.05) +
                           ", 0, 1.5], size: [0.1, 40, 40], material: bricks}\n";
  const World world = World::parse(yaml, "patch.yaml");
  StereoRenderer renderer(world, calib);
  const StereoFrame f = renderer.render(camera_pose());
  ASSERT_NEAR(f.depth.at<float>(240, 320), Z, 1e-5);
  int compared = 0, max_diff = 0;
  double mean_diff = 0;
  for (int v = 0; v < calib.height; ++v)
    for (int u = 20; u < calib.width; ++u) {
      const int diff = std::abs(int(f.left.at<uint8_t>(v, u)) - int(f.right.at<uint8_t>(v, u - 20)));
      max_diff = std::max(max_diff, diff);
      mean_diff += diff;
      ++compared;
    }
  mean_diff /= compared;
  EXPECT_LE(max_diff, 1);
  EXPECT_LT(mean_diff, 0.02);
  // And the texture really has contrast (otherwise the test proves nothing).
  cv::Scalar mean, stddev;
  cv::meanStdDev(f.left, mean, stddev);
  EXPECT_GT(stddev[0], 15.0);
  // A shift by 19 or 21 px does not match.
  double off = 0;
  for (int v = 0; v < calib.height; ++v)
    for (int u = 21; u < calib.width; ++u)
      off += std::abs(int(f.left.at<uint8_t>(v, u)) - int(f.right.at<uint8_t>(v, u - 21)));
  EXPECT_GT(off / compared, 2.5);  // 100x the error at the true disparity
}

TEST(Renderer, DeterministicAcrossRunsThreadsAndTraceModes) {
  const World world = World::load(resolve_world_path("experiment1"));
  const StereoCalibration calib = default_sim_calibration(320, 240);
  const Eigen::Isometry3d T = pose_from_xyz_ypr(world.start(), world.start_yaw());
  RenderOptions o;
  o.threads = 2;
  StereoRenderer a(world, calib, o);
  const StereoFrame f1 = a.render(T, 1.0);
  const StereoFrame f2 = a.render(T, 1.0);
  o.threads = 1;
  o.mode = TraceMode::kEmbreeSingle;
  StereoRenderer b(world, calib, o);
  const StereoFrame f3 = b.render(T, 1.0);
  o.mode = TraceMode::kBruteForce;
  StereoRenderer c(world, calib, o);
  const StereoFrame f4 = c.render(T, 1.0);
  for (const StereoFrame* f : {&f2, &f3, &f4}) {
    EXPECT_EQ(cv::countNonZero(f->left != f1.left), 0);
    EXPECT_EQ(cv::countNonZero(f->right != f1.right), 0);
    cv::Mat same;
    cv::compare(f->depth, f1.depth, same, cv::CMP_EQ);
    EXPECT_EQ(cv::countNonZero(same), f1.depth.rows * f1.depth.cols);
  }
}

TEST(Renderer, SeededNoiseGainAndRgb) {
  const World world = World::parse(kScene, "scene.yaml");
  const StereoCalibration calib = default_sim_calibration(160, 120);
  StereoRenderer clean(world, calib);
  RenderOptions o;
  o.noise_sigma = 4.0;
  o.noise_seed = 42;
  o.rgb = true;
  StereoRenderer noisy(world, calib, o);
  const StereoFrame c = clean.render(camera_pose());
  const StereoFrame n1 = noisy.render(camera_pose());
  const StereoFrame n2 = noisy.render(camera_pose());
  EXPECT_EQ(cv::countNonZero(n1.left != n2.left), 0);
  cv::Mat diff;
  cv::subtract(n1.left, c.left, diff, cv::noArray(), CV_32F);
  cv::Scalar mean, sd;
  cv::meanStdDev(diff, mean, sd);
  EXPECT_NEAR(sd[0], 4.0, 0.6);
  EXPECT_NEAR(mean[0], 0.0, 0.5);
  ASSERT_EQ(n1.left_rgb.type(), CV_8UC3);
  o.noise_seed = 43;
  StereoRenderer other(world, calib, o);
  EXPECT_GT(cv::countNonZero(other.render(camera_pose()).left != n1.left), 1000);
  o = RenderOptions();
  o.gain = 0.5;
  StereoRenderer dark(world, calib, o);
  EXPECT_LT(cv::mean(dark.render(camera_pose()).left)[0], 0.6 * cv::mean(c.left)[0]);
}

TEST(Renderer, MovingPersonAppearsWhereTheWorldSaysAtTimeT) {
  const char* yaml = R"(name: walk
ground: {height: 0.0, material: grass}
people:
  - {name: p, waypoints: [[6, -3], [6, 3]], speed: 1.4}
)";
  const World world = World::parse(yaml, "walk.yaml");
  const StereoCalibration calib = default_sim_calibration();
  StereoRenderer renderer(world, calib);
  for (double t : {0.5, 2.0, 3.5}) {
    const StereoFrame f = renderer.render(camera_pose(), t);
    const Eigen::Vector2d xy = world.people()[0].position(t);
    Eigen::Vector2d uv;
    double z;
    ASSERT_TRUE(renderer.project(camera_pose(), Vector3d(xy.x() - 0.25, xy.y(), 1.5), &uv, nullptr, &z));
    const float d = f.depth.at<float>(static_cast<int>(std::lround(uv.y())), static_cast<int>(std::lround(uv.x())));
    EXPECT_NEAR(d, z, 0.02) << "t=" << t;  // the front of the capsule at eye height
  }
  EXPECT_THROW(renderer.render(camera_pose(), NAN), kestrel::InputError);
  Eigen::Isometry3d bad = camera_pose();
  bad.translation().x() = NAN;
  EXPECT_THROW(renderer.render(bad), kestrel::InputError);
}
