// StereoOdometry end to end: rendered stereo sequence with known motion (textured plane from
// a real photo), tracking loss -> reset, frames, bad input, and the real EuRoC excerpt
// (stationary camera: no reset, small drift, ATE against ground truth).
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <filesystem>

#include "kestrel/common/error.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/features/stereo_sequence.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"
#include "kestrel/stereo_odometry/trajectory_metrics.h"

namespace so = kestrel::stereo_odometry;
namespace kf = kestrel::features;

namespace {
const std::string kData = "../shared/data/";

/// Renders a fronto-parallel textured plane at depth 4 m (world = first left camera frame)
/// seen by a rectified stereo pair whose left camera sits at `c` (optical frame, no rotation).
struct PlaneWorld {
  cv::Mat texture;
  kestrel::StereoCalibration calib;
  double depth = 4.0, metres_per_texel = 0.006;
  PlaneWorld() {
    texture = cv::imread(kData + "opencv-aloe/aloeL.jpg", cv::IMREAD_GRAYSCALE);
    if (!texture.empty()) cv::GaussianBlur(texture, texture, cv::Size(0, 0), 1.0);
    calib.width = 640;
    calib.height = 480;
    calib.fx = calib.fy = 450;
    calib.cx = 319.5;
    calib.cy = 239.5;
    calib.baseline_m = 0.12;
    calib.fill_rectified_projections();
  }
  cv::Mat render(const Eigen::Vector3d& c) const {
    const double z = depth - c.z();
    const double s = calib.fx * metres_per_texel / z;
    const double a0 = texture.cols / 2.0, b0 = texture.rows / 2.0;
    const cv::Matx23d M(s, 0, calib.cx - calib.fx * (a0 * metres_per_texel + c.x()) / z, 0, s,
                        calib.cy - calib.fy * (b0 * metres_per_texel + c.y()) / z);
    cv::Mat out;
    cv::warpAffine(texture, out, M, cv::Size(calib.width, calib.height), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    return out;
  }
  std::pair<cv::Mat, cv::Mat> pair(const Eigen::Vector3d& c) const {
    return {render(c), render(c + Eigen::Vector3d(calib.baseline_m, 0, 0))};
  }
};

const Eigen::Vector3d kStep(0.02, -0.01, 0.05);  // per frame, optical frame: right, up, forward
}  // namespace

TEST(StereoOdometry, DefaultCameraToBaseMapsOpticalAxesToBodyAxes) {
  const Eigen::Isometry3d T = so::default_T_base_camera();
  EXPECT_TRUE((T.linear() * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitX()));   // forward
  EXPECT_TRUE((T.linear() * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitY()));  // right
  EXPECT_TRUE((T.linear() * Eigen::Vector3d::UnitY()).isApprox(-Eigen::Vector3d::UnitZ()));  // down
  EXPECT_NEAR(T.linear().determinant(), 1.0, 1e-12);
}

TEST(StereoOdometry, RecoversKnownMotionOnRenderedSequence) {
  PlaneWorld world;
  if (world.texture.empty()) GTEST_SKIP() << "opencv-aloe missing";
  so::StereoOdometry vo(world.calib);
  const int frames = 20;
  so::OdometryResult r;
  int keyframes = 0;
  for (int k = 0; k < frames; ++k) {
    const auto [l, rr] = world.pair(kStep * k);
    r = vo.process(0.05 * k, l, rr);
    EXPECT_NE(r.status, so::TrackingStatus::kLost) << "frame " << k << ": " << r.status_reason;
    if (k > 0) {
      EXPECT_GT(r.inliers, 50) << k;
    }
    keyframes += r.is_keyframe;
  }
  // Optical (x right, y down, z fwd) step -> base (x fwd, y left, z up).
  const Eigen::Vector3d expected = (frames - 1) * Eigen::Vector3d(kStep.z(), -kStep.x(), -kStep.y());
  const Eigen::Vector3d got = r.T_odom_base.translation();
  std::printf("rendered: expected (%.3f %.3f %.3f) got (%.3f %.3f %.3f), error %.4f m over %.3f m, %d keyframes\n",
              expected.x(), expected.y(), expected.z(), got.x(), got.y(), got.z(), (got - expected).norm(),
              expected.norm(), keyframes);
  EXPECT_LT((got - expected).norm(), 0.03 * expected.norm());
  EXPECT_LT(Eigen::AngleAxisd(r.T_odom_base.linear()).angle(), 0.5 * M_PI / 180);
  // Twist from the Kalman filter: ~ step / 0.05 s in base_link.
  EXPECT_NEAR(r.twist[0], kStep.z() / 0.05, 0.15);
  EXPECT_NEAR(r.twist[1], -kStep.x() / 0.05, 0.15);
  // 1 m of travel with 0.25 m keyframe spacing: several keyframes, each with 3D points.
  EXPECT_GE(keyframes, 3);
  const auto& key = vo.last_keyframe();
  EXPECT_EQ(key.keypoints.size(), key.points_camera.size());
  EXPECT_EQ(int(key.keypoints.size()), key.descriptors.rows);
  ASSERT_FALSE(key.points_camera.empty());
  EXPECT_NEAR(key.points_camera[0].z(), world.depth - (key.T_odom_base.translation().x()), 0.3);
  // Covariances: symmetric, positive, growing with distance.
  EXPECT_TRUE(r.pose_covariance.isApprox(r.pose_covariance.transpose(), 1e-9));
  EXPECT_GT(r.pose_covariance(0, 0), 0);
  EXPECT_GT(r.delta_covariance.diagonal().minCoeff(), 0);
}

namespace {
/// Runs the plane sequence with blank frames (camera covered: nothing to track) at `blank`.
struct LossRun {
  std::vector<so::OdometryResult> results;
  std::vector<Eigen::Vector3d> pos;
};
LossRun run_with_blank_frames(const PlaneWorld& world, int frames, const std::vector<int>& blank,
                              so::StereoOdometryOptions options = {}) {
  so::StereoOdometry vo(world.calib, options);
  const cv::Mat covered(480, 640, CV_8UC1, cv::Scalar(128));
  LossRun run;
  for (int k = 0; k < frames; ++k) {
    const bool is_blank = std::find(blank.begin(), blank.end(), k) != blank.end();
    const auto [l, rr] = world.pair(kStep * k);
    const so::OdometryResult r = is_blank ? vo.process(0.05 * k, covered, covered) : vo.process(0.05 * k, l, rr);
    if (r.status != so::TrackingStatus::kOk || r.recovered)
      std::printf("frame %d: %s (%s)\n", k, so::to_string(r.status), r.status_reason.c_str());
    run.results.push_back(r);
    run.pos.push_back(r.T_odom_base.translation());
  }
  return run;
}
const Eigen::Vector3d kStepBase(kStep.z(), -kStep.x(), -kStep.y());  // optical -> base_link
}  // namespace

TEST(StereoOdometry, TrackingLossRecoversAgainstTheLastTrackedFrame) {
  PlaneWorld world;
  if (world.texture.empty()) GTEST_SKIP() << "opencv-aloe missing";
  const LossRun run = run_with_blank_frames(world, 16, {8});
  for (int k = 0; k < 16; ++k)
    if (k != 8) {
      EXPECT_EQ(run.results[k].status, so::TrackingStatus::kOk) << k;
    }
  EXPECT_EQ(run.results[8].status, so::TrackingStatus::kLost);
  EXPECT_TRUE(run.pos[8].isApprox(run.pos[7])) << "a lost frame holds the last good pose";
  EXPECT_TRUE(run.results[9].recovered) << run.results[9].status_reason;
  EXPECT_EQ(run.results[9].reference_age, 2) << "measured against frame 7, across the lost one";
  EXPECT_FALSE(run.results[10].recovered);
  // The motion over the loss is kept: frame 9 is two steps on from 7, not one.
  EXPECT_LT(((run.pos[9] - run.pos[7]) - 2 * kStepBase).norm(), 0.02);
  EXPECT_LT(((run.pos[15] - run.pos[0]) - 15 * kStepBase).norm(), 0.04);
}

TEST(StereoOdometry, SeveralLostFramesWithinTheGapAreRecoveredWithTheFilterKept) {
  PlaneWorld world;
  if (world.texture.empty()) GTEST_SKIP() << "opencv-aloe missing";
  // 4 covered frames (0.25 s from frame 7 to frame 12): more than the 3 losses after which the
  // filter is otherwise reset, less than recovery_max_gap_s.
  const LossRun run = run_with_blank_frames(world, 20, {8, 9, 10, 11});
  for (int k = 8; k <= 11; ++k) {
    EXPECT_EQ(run.results[k].status, so::TrackingStatus::kLost) << k;
    EXPECT_TRUE(run.pos[k].isApprox(run.pos[7])) << k;
  }
  EXPECT_EQ(run.results[12].status, so::TrackingStatus::kOk) << run.results[12].status_reason;
  EXPECT_TRUE(run.results[12].recovered);
  EXPECT_FALSE(run.results[12].against_reference);
  EXPECT_EQ(run.results[12].reference_age, 5);
  EXPECT_LT(((run.pos[12] - run.pos[7]) - 5 * kStepBase).norm(), 0.03);
  // The filter kept its velocity: the twist right after the recovery is the sequence's.
  EXPECT_NEAR(run.results[12].twist[0], kStepBase.x() / 0.05, 0.15);
  for (int k = 13; k < 20; ++k) EXPECT_EQ(run.results[k].status, so::TrackingStatus::kOk) << k;
}

TEST(StereoOdometry, TrackingLossLongerThanTheRecoveryGapResetsFromTheLastGoodPose) {
  PlaneWorld world;
  if (world.texture.empty()) GTEST_SKIP() << "opencv-aloe missing";
  // recovery off: the thesis' reset. Frame 9 can only be matched against the blank frame.
  so::StereoOdometryOptions reset_only;
  reset_only.recovery_max_gap_s = 0;
  for (const auto& [options, blank] : {std::pair{reset_only, std::vector<int>{8}},
                                      // 0.6 s since frame 7 > recovery_max_gap_s (0.5 s)
                                      std::pair{so::StereoOdometryOptions{}, std::vector<int>{8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18}}}) {
    const LossRun run = run_with_blank_frames(world, 26, blank, options);
    const int last_blank = blank.back();
    for (int k = 0; k < 8; ++k) EXPECT_EQ(run.results[k].status, so::TrackingStatus::kOk) << k;
    for (int k = 8; k <= last_blank + 1; ++k) {
      EXPECT_EQ(run.results[k].status, so::TrackingStatus::kLost) << k << " (a blank frame is no reference)";
      EXPECT_TRUE(run.pos[k].isApprox(run.pos[7])) << k << ": lost frames hold the last good pose";
    }
    EXPECT_EQ(run.results[last_blank + 2].status, so::TrackingStatus::kReset);
    EXPECT_FALSE(run.results[last_blank + 2].recovered);
    for (int k = last_blank + 3; k < 26; ++k) EXPECT_EQ(run.results[k].status, so::TrackingStatus::kOk) << k;
    // After the reset the motion is tracked again; the gap 7 -> last_blank + 1 is not.
    EXPECT_LT(((run.pos[last_blank + 2] - run.pos[7]) - kStepBase).norm(), 0.02);
    EXPECT_LT(((run.pos[25] - run.pos[last_blank + 2]) - (23 - last_blank) * kStepBase).norm(), 0.04);
  }
}

TEST(StereoOdometry, BadInputThrowsInputError) {
  PlaneWorld world;
  so::StereoOdometry vo(world.calib);
  const cv::Mat img(480, 640, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW(vo.process(0.0, cv::Mat(), img), kestrel::InputError);
  EXPECT_THROW(vo.process(0.0, img, cv::Mat(240, 320, CV_8UC1)), kestrel::InputError);
  EXPECT_THROW(vo.process(0.0, cv::Mat(240, 320, CV_8UC1, cv::Scalar(0)), cv::Mat(240, 320, CV_8UC1)),
               kestrel::InputError);
  EXPECT_THROW(vo.process(NAN, img, img), kestrel::InputError);
  EXPECT_THROW(vo.process(0.0, cv::Mat(480, 640, CV_32F, cv::Scalar(0)), img), kestrel::InputError);
  vo.process(1.0, img, img);
  EXPECT_THROW(vo.process(1.0, img, img), kestrel::InputError) << "time must increase";
  kestrel::StereoCalibration bad = world.calib;
  bad.baseline_m = 0;
  EXPECT_THROW(so::StereoOdometry{bad}, kestrel::InputError);
  so::StereoOdometryOptions o;
  o.min_inliers = 1;
  EXPECT_THROW((so::StereoOdometry{world.calib, o}), std::invalid_argument);
}

TEST(StereoOdometry, RealEurocStationaryCameraNoResetSmallDrift) {
  const std::string dir = kData + "euroc-V1_01-micro";
  if (!std::filesystem::exists(dir + "/mav0")) GTEST_SKIP() << "EuRoC excerpt missing";
  const auto seq = kf::StereoSequence::open(dir, "euroc");
  so::StereoOdometryOptions o;
  o.T_base_camera = seq.T_body_left_camera();
  so::StereoOdometry vo(seq.rectified(), o);
  kestrel::Trajectory est;
  int not_ok = 0, min_inliers = 1 << 30;
  for (size_t i = 0; i < seq.size(); ++i) {
    const auto f = seq.frame(i);
    const auto r = vo.process(f.t, f.left, f.right);
    if (i > 0) {
      not_ok += r.status != so::TrackingStatus::kOk;
      min_inliers = std::min(min_inliers, r.inliers);
    }
    est.push_back({f.t, r.T_odom_base});
  }
  const auto gt = kestrel::read_trajectory(dir + "/groundtruth/V1_01_easy_vicon2gt_tum.txt", kestrel::TrajectoryFormat::kTum);
  const auto ate = so::absolute_trajectory_error(est, gt);
  std::printf("EuRoC V1_01 excerpt: %zu frames, min inliers %d, end-to-start %.4f m, max excursion %.4f m, "
              "ATE rmse %.4f m over %zu poses (ground truth moved %.4f m)\n",
              est.size(), min_inliers, ate.estimate_travel_m, ate.max_excursion_m, ate.rmse_m, ate.pairs,
              ate.groundtruth_travel_m);
  EXPECT_EQ(not_ok, 0);
  EXPECT_GT(min_inliers, 30);
  EXPECT_GT(ate.pairs, 80u);
  EXPECT_LT(ate.max_excursion_m, 0.05);
  EXPECT_LT(ate.rmse_m, 0.03);
}

TEST(TrajectoryMetrics, UmeyamaRecoversAKnownTransform) {
  std::vector<Eigen::Vector3d> a, b;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(1, -2, 0.5);
  for (int i = 0; i < 20; ++i) {
    a.emplace_back(std::sin(i), std::cos(0.3 * i), 0.1 * i);
    b.push_back(T * a.back());
  }
  const Eigen::Isometry3d E = so::umeyama_se3(a, b);
  EXPECT_TRUE(E.matrix().isApprox(T.matrix(), 1e-9));
}

TEST(TrajectoryMetrics, RelativeErrorOfAScaledTrajectory) {
  kestrel::Trajectory gt, est;
  for (int i = 0; i < 200; ++i) {
    kestrel::StampedPose p;
    p.t = 0.05 * i;
    p.T_world_body.translation() = Eigen::Vector3d(0.1 * i, 0, 0);
    gt.push_back(p);
    p.T_world_body.translation() *= 1.02;  // 2 % scale error
    est.push_back(p);
  }
  const auto r = so::relative_translation_error(est, gt, 5.0);
  EXPECT_GT(r.segments, 100u);
  EXPECT_NEAR(r.mean_percent, 2.0, 1e-6);
  EXPECT_NEAR(so::relative_translation_error(gt, gt, 5.0).mean_percent, 0.0, 1e-12);
}

namespace {
kestrel::StereoCalibration sim_like_calibration(int width, int height, double fx) {
  kestrel::StereoCalibration c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = fx;
  c.cx = 0.5 * (width - 1);
  c.cy = 0.5 * (height - 1);
  c.baseline_m = 0.23;
  c.fill_rectified_projections();
  return c;
}
}  // namespace

// 320x240 at fx = 210 must use the same angular windows as 640x480 at fx = 420 (the 2 px inlier gate
// at fx = 210 let the VO drift 5x more, docs/odometry.md).
TEST(StereoOdometryOptions, PixelSizesScaleWithTheFocalLength) {
  const so::StereoOdometryOptions defaults;
  const so::StereoOdometry half(sim_like_calibration(320, 240, 210), defaults);
  EXPECT_DOUBLE_EQ(half.options().estimator.inlier_threshold_px, 0.5 * defaults.estimator.inlier_threshold_px);
  EXPECT_DOUBLE_EQ(half.options().search_radius_px, 0.5 * defaults.search_radius_px);
  EXPECT_DOUBLE_EQ(half.options().circle_radius_px, 0.5 * defaults.circle_radius_px);
  EXPECT_EQ(half.options().features.bucketing.cell_size_px, defaults.features.bucketing.cell_size_px / 2);
  EXPECT_DOUBLE_EQ(half.options().stereo.max_dy, defaults.stereo.max_dy);  // rectification tolerance

  const so::StereoOdometry full(sim_like_calibration(640, 480, 420), defaults);
  EXPECT_DOUBLE_EQ(full.options().estimator.inlier_threshold_px, defaults.estimator.inlier_threshold_px);
  EXPECT_DOUBLE_EQ(full.options().search_radius_px, defaults.search_radius_px);

  so::StereoOdometryOptions as_given;
  as_given.reference_focal_px = 0;
  const so::StereoOdometry unscaled(sim_like_calibration(320, 240, 210), as_given);
  EXPECT_DOUBLE_EQ(unscaled.options().estimator.inlier_threshold_px, defaults.estimator.inlier_threshold_px);

  as_given.reference_focal_px = -1;
  EXPECT_THROW(so::StereoOdometry(sim_like_calibration(320, 240, 210), as_given), std::invalid_argument);
}

// The adaptive SURF threshold drops on a sparse image (towards the floor) and never rises above the
// configured threshold on a busy one.
TEST(StereoOdometry, AdaptiveThresholdFollowsTheDetectionCount) {
  const auto calib = sim_like_calibration(320, 240, 210);
  so::StereoOdometryOptions adaptive;  // off by default (it costs relocalisation across sessions)
  adaptive.target_detections = 800;
  so::StereoOdometry vo(calib, adaptive);
  const double base = vo.options().features.surf.hessian_threshold;
  cv::Mat sparse(240, 320, CV_8UC1, cv::Scalar(128));
  for (int k = 0; k < 12; ++k) cv::circle(sparse, {20 + 25 * k, 60 + 10 * (k % 3)}, 4, cv::Scalar(k % 2 ? 230 : 20), -1);
  double last = 0;
  for (int i = 0; i < 8; ++i) last = vo.process(0.1 * i, sparse, sparse).detector_threshold;
  EXPECT_LT(last, 0.1 * base);
  EXPECT_GE(last, base * vo.options().min_threshold_fraction * (1 - 1e-12));

  // (At 320x240 SURF's step-2 sampling saturates near 370 detections, so the busy case is 640x480.)
  cv::Mat busy(480, 640, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(busy, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(busy, busy, cv::Size(0, 0), 1.2);
  so::StereoOdometry vo2(sim_like_calibration(640, 480, 420), adaptive);
  for (int i = 0; i < 4; ++i) {
    const auto r = vo2.process(0.1 * i, busy, busy);
    EXPECT_GT(r.detected_left, vo2.options().target_detections);
    EXPECT_DOUBLE_EQ(r.detector_threshold, base);
  }
}

namespace {
/// The plane seen from `c` with independent sensor noise (sigma 2 grey levels) per image.
std::pair<cv::Mat, cv::Mat> noisy_pair(const PlaneWorld& world, const Eigen::Vector3d& c, int seed) {
  auto [l, r] = world.pair(c);
  cv::RNG rng{uint64_t(seed)};
  for (cv::Mat* img : {&l, &r}) {
    cv::Mat noise(img->size(), CV_16SC1);
    rng.fill(noise, cv::RNG::NORMAL, 0, 2.0);
    cv::Mat sum;
    img->convertTo(sum, CV_16SC1);
    sum += noise;
    sum.convertTo(*img, CV_8UC1);
  }
  return {l, r};
}
}  // namespace

// A hovering camera (still, fresh sensor noise every frame) is measured against the first frame the
// whole time, so its pose error stays that of one measurement instead of a random walk over frames
// (the median over the frames: single measurements scatter by up to ~1.5 mm either way).
TEST(StereoOdometry, HoveringCameraIsTrackedAgainstOneReferenceAndDoesNotDrift) {
  PlaneWorld world;
  if (world.texture.empty()) GTEST_SKIP() << "opencv-aloe missing";
  const int kFrames = 60;
  auto run = [&](bool reference_tracking, int* max_age) {
    so::StereoOdometryOptions o;
    o.reference_tracking = reference_tracking;
    so::StereoOdometry vo(world.calib, o);
    std::vector<double> errors;
    *max_age = 0;
    for (int k = 0; k < kFrames; ++k) {
      const auto [l, r] = noisy_pair(world, Eigen::Vector3d::Zero(), 100 + k);
      const auto res = vo.process(0.05 * k, l, r);
      EXPECT_NE(res.status, so::TrackingStatus::kLost) << k << ": " << res.status_reason;
      errors.push_back(res.T_odom_base.translation().norm());
      // Composing with the reference's inverse must not let rounding grow (it did, x3 a frame).
      const Eigen::Matrix3d R = res.T_odom_base.linear();
      EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12) << k;
      *max_age = std::max(*max_age, res.reference_age);
      if (reference_tracking && k >= 2) {
        EXPECT_TRUE(res.against_reference) << k;
      }
    }
    std::nth_element(errors.begin(), errors.begin() + kFrames / 2, errors.end());
    return errors[kFrames / 2];
  };
  int age_ref = 0, age_f2f = 0;
  const double drift_ref = run(true, &age_ref), drift_f2f = run(false, &age_f2f);
  std::printf("hover %d frames: median position error %.3f mm against the reference, %.3f mm frame to frame\n",
              kFrames, 1e3 * drift_ref, 1e3 * drift_f2f);
  EXPECT_EQ(age_ref, kFrames - 1) << "every frame is measured against the first one";
  EXPECT_EQ(age_f2f, 1);
  EXPECT_LT(drift_ref, 0.5 * drift_f2f);
  EXPECT_LT(drift_ref, 0.0005);
}

// In motion the reference is replaced once the motion since it exceeds the limit; the trajectory stays
// as accurate as frame to frame.
TEST(StereoOdometry, ReferenceSwitchesAfterTheMotionLimit) {
  PlaneWorld world;
  if (world.texture.empty()) GTEST_SKIP() << "opencv-aloe missing";
  so::StereoOdometryOptions o;
  o.reference_max_translation_m = 0.15;  // kStep is 5.5 cm per frame: a new reference every 3 frames
  so::StereoOdometry vo(world.calib, o);
  int max_age = 0, switches = 0;
  so::OdometryResult r;
  for (int k = 0; k < 20; ++k) {
    const auto [l, rr] = world.pair(kStep * k);
    r = vo.process(0.05 * k, l, rr);
    ASSERT_EQ(r.status, so::TrackingStatus::kOk) << k << ": " << r.status_reason;
    max_age = std::max(max_age, r.reference_age);
    if (k > 0 && r.reference_age == 1) ++switches;
  }
  EXPECT_EQ(max_age, 3);
  EXPECT_GE(switches, 5);
  const Eigen::Vector3d expected = 19 * Eigen::Vector3d(kStep.z(), -kStep.x(), -kStep.y());
  EXPECT_LT((r.T_odom_base.translation() - expected).norm(), 0.03 * expected.norm());
}

// With the adaptive threshold on, tracking uses more (weaker) features, but a keyframe's signature for
// SLAM is exactly what the configured threshold gives for that image: the same as a fixed-threshold VO
// that sees the image as its first frame, whatever the adaptation did before.
TEST(StereoOdometry, KeyframeSignatureIsThatOfTheConfiguredThreshold) {
  PlaneWorld world;
  if (world.texture.empty()) GTEST_SKIP() << "opencv-aloe missing";
  so::StereoOdometryOptions adaptive;
  adaptive.target_detections = 5000;  // more than the plane gives: the threshold keeps dropping
  adaptive.keyframe_translation_m = 0.1;
  adaptive.features.max_features = 0;  // no strongest-N cap or bucketing: a lower threshold adds points
  adaptive.features.bucketing = {0, 0};
  so::StereoOdometryOptions configured = adaptive;
  configured.target_detections = 0;
  so::StereoOdometry vo(world.calib, adaptive);
  const double base = vo.options().features.surf.hessian_threshold;
  int compared = 0;
  for (int k = 0; k < 12; ++k) {
    const auto [l, rr] = world.pair(kStep * k);
    const auto r = vo.process(0.05 * k, l, rr);
    ASSERT_NE(r.status, so::TrackingStatus::kLost) << k << ": " << r.status_reason;
    if (!r.is_keyframe || !(r.detector_threshold < base)) continue;
    so::StereoOdometry fixed(world.calib, configured);
    fixed.process(0.0, l, rr);
    const so::Keyframe &got = vo.last_keyframe(), &want = fixed.last_keyframe();
    EXPECT_GT(r.stereo_matches, int(got.keypoints.size())) << "tracking used the lower threshold's extra points";
    ASSERT_EQ(got.keypoints.size(), want.keypoints.size()) << k;
    ASSERT_EQ(got.points_camera.size(), got.keypoints.size());
    ASSERT_EQ(got.track_ids.size(), got.keypoints.size());
    for (size_t i = 0; i < want.keypoints.size(); ++i) {
      EXPECT_EQ(got.keypoints[i].pt, want.keypoints[i].pt) << k << " " << i;
      EXPECT_TRUE(got.points_camera[i].isApprox(want.points_camera[i])) << k << " " << i;
    }
    EXPECT_EQ(cv::norm(got.descriptors, want.descriptors, cv::NORM_INF), 0.0) << k;
    ++compared;
  }
  EXPECT_GE(compared, 3) << "keyframes taken while the threshold was adapted";
}
