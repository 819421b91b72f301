// Motion estimator: analytic Jacobian vs numeric differentiation, exact recovery, noise,
// outliers, covariance consistency, degenerate input.
#include <gtest/gtest.h>

#include <random>

#include "kestrel/stereo_odometry/motion_estimator.h"

namespace so = kestrel::stereo_odometry;
using Vector6d = Eigen::Matrix<double, 6, 1>;

namespace {
so::StereoCamera camera() { return {458.0, 457.0, 367.0, 248.0, 0.11}; }

Eigen::Isometry3d motion(double deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(deg * M_PI / 180, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

std::vector<so::StereoCorrespondence> make_scene(const Eigen::Isometry3d& T, int n, double noise_px,
                                                 double outlier_fraction, std::mt19937& rng,
                                                 std::vector<bool>* is_outlier = nullptr) {
  const auto cam = camera();
  std::uniform_real_distribution<double> ux(-6, 6), uy(-3, 3), uz(3, 25), upix(0, 700);
  std::normal_distribution<double> noise(0, noise_px);
  std::bernoulli_distribution outlier(outlier_fraction);
  std::vector<so::StereoCorrespondence> out;
  if (is_outlier) is_outlier->clear();
  while (int(out.size()) < n) {
    const Eigen::Vector3d X(ux(rng), uy(rng), uz(rng));
    Eigen::Vector4d uv;
    if (!so::project_stereo(cam, T, X, &uv)) continue;
    if (uv[0] < 0 || uv[0] > 752 || uv[1] < 0 || uv[1] > 480) continue;
    so::StereoCorrespondence c{X, Eigen::Vector2d(uv[0] + noise(rng), uv[1] + noise(rng)),
                               Eigen::Vector2d(uv[2] + noise(rng), uv[3] + noise(rng))};
    const bool o = outlier(rng);
    if (o) {
      const double du = upix(rng) - 350, dv = upix(rng) * 0.5 - 175;
      c.left_cur += Eigen::Vector2d(du, dv);
      c.right_cur += Eigen::Vector2d(du, dv);
    }
    out.push_back(c);
    if (is_outlier) is_outlier->push_back(o);
  }
  return out;
}

double rotation_error_deg(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  return Eigen::AngleAxisd(A.linear().transpose() * B.linear()).angle() * 180 / M_PI;
}
}  // namespace

TEST(MotionEstimator, AnalyticJacobianMatchesNumericDifferentiation) {
  const auto cam = camera();
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d T = motion(10 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)) + Eigen::Vector3d(0, 1e-3, 0),
                                       Eigen::Vector3d(0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng)));
    const Eigen::Vector3d X(3 * u(rng), 2 * u(rng), 6 + 3 * u(rng));
    Eigen::Vector4d uv;
    Eigen::Matrix<double, 4, 6> J;
    ASSERT_TRUE(so::project_stereo(cam, T, X, &uv, &J));
    Eigen::Matrix<double, 4, 6> Jn;
    const double h = 1e-6;
    for (int k = 0; k < 6; ++k) {
      Vector6d d = Vector6d::Zero();
      d[k] = h;
      Eigen::Vector4d up, um;
      so::project_stereo(cam, so::apply_delta(d, T), X, &up);
      so::project_stereo(cam, so::apply_delta(-d, T), X, &um);
      Jn.col(k) = (up - um) / (2 * h);
    }
    EXPECT_LT((J - Jn).cwiseAbs().maxCoeff(), 1e-4 * (1 + J.cwiseAbs().maxCoeff())) << "trial " << trial << "\n"
                                                                                  << J << "\n\n" << Jn;
  }
  // A deliberately wrong Jacobian (rotation block sign flipped) is caught by the same check.
  Eigen::Vector4d uv;
  Eigen::Matrix<double, 4, 6> J;
  const Eigen::Isometry3d T = motion(5, Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0.1, 0, 0.2));
  so::project_stereo(cam, T, Eigen::Vector3d(1, -0.5, 5), &uv, &J);
  Eigen::Matrix<double, 4, 6> wrong = J;
  wrong.rightCols<3>() *= -1;
  Vector6d d = Vector6d::Zero();
  d[4] = 1e-6;
  Eigen::Vector4d up, um;
  so::project_stereo(cam, so::apply_delta(d, T), Eigen::Vector3d(1, -0.5, 5), &up);
  so::project_stereo(cam, so::apply_delta(-d, T), Eigen::Vector3d(1, -0.5, 5), &um);
  EXPECT_GT(((up - um) / 2e-6 - wrong.col(4)).norm(), 1.0);
}

TEST(MotionEstimator, ExactRecoveryFromNoiseFreeData) {
  std::mt19937 rng(2);
  const Eigen::Isometry3d T = motion(4, Eigen::Vector3d(0.2, 1, 0.1), Eigen::Vector3d(0.12, -0.03, 0.35));
  const auto c = make_scene(T, 150, 0.0, 0.0, rng);
  so::MotionEstimator est;
  const auto r = est.estimate(camera(), c);
  ASSERT_TRUE(r.success);
  EXPECT_EQ(r.num_inliers, 150);
  EXPECT_LT((r.T_cur_prev.translation() - T.translation()).norm(), 1e-7);
  EXPECT_LT(rotation_error_deg(r.T_cur_prev, T), 1e-6);
  EXPECT_LT(r.rms_px, 1e-6);
}

TEST(MotionEstimator, NoiseRobustnessAndConsistentCovariance) {
  std::mt19937 rng(3);
  double nees_sum = 0;
  const int trials = 20;
  for (int k = 0; k < trials; ++k) {
    const Eigen::Isometry3d T = motion(2 + k * 0.1, Eigen::Vector3d(0.1, 1, -0.2), Eigen::Vector3d(0.05, 0.02, 0.25));
    const auto c = make_scene(T, 200, 0.5, 0.0, rng);
    so::MotionEstimatorOptions o;
    o.seed = 100 + k;
    so::MotionEstimator est(o);
    const auto r = est.estimate(camera(), c);
    ASSERT_TRUE(r.success);
    EXPECT_GT(r.num_inliers, 190);
    EXPECT_LT((r.T_cur_prev.translation() - T.translation()).norm(), 0.02);
    EXPECT_LT(rotation_error_deg(r.T_cur_prev, T), 0.15);
    // Normalised estimation error squared of delta = log(T_true * T_est^-1), ~chi2(6).
    const Eigen::Isometry3d E = T * r.T_cur_prev.inverse();
    Vector6d e;
    const Eigen::AngleAxisd aa(E.linear());
    e.head<3>() = E.translation();
    e.tail<3>() = aa.angle() * aa.axis();
    nees_sum += e.dot(r.covariance.ldlt().solve(e));
  }
  const double nees = nees_sum / trials;
  std::printf("mean NEES %.2f (expected ~6 for a consistent covariance)\n", nees);
  EXPECT_GT(nees, 1.5);
  EXPECT_LT(nees, 18.0);
}

TEST(MotionEstimator, RejectsOutliers) {
  std::mt19937 rng(4);
  const Eigen::Isometry3d T = motion(3, Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(-0.1, 0.0, 0.4));
  std::vector<bool> truth;
  const auto c = make_scene(T, 300, 0.3, 0.4, rng, &truth);
  so::MotionEstimator est;
  const auto r = est.estimate(camera(), c);
  ASSERT_TRUE(r.success);
  EXPECT_LT((r.T_cur_prev.translation() - T.translation()).norm(), 0.01);
  EXPECT_LT(rotation_error_deg(r.T_cur_prev, T), 0.1);
  int tp = 0, fp = 0, n_in = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    n_in += !truth[i];
    tp += r.inliers[i] && !truth[i];
    fp += r.inliers[i] && truth[i];
  }
  EXPECT_GT(tp, 0.97 * n_in);
  EXPECT_LT(fp, 3);
  // Plain least squares on everything (no RANSAC) is far off: the test data really is hard.
  std::vector<int> all(c.size());
  for (size_t i = 0; i < c.size(); ++i) all[i] = int(i);
  Eigen::Isometry3d T_ls = Eigen::Isometry3d::Identity();
  so::refine_motion(camera(), c, all, 30, &T_ls);
  EXPECT_GT((T_ls.translation() - T.translation()).norm(), 0.05);
}

TEST(MotionEstimator, TooFewCorrespondencesFail) {
  std::mt19937 rng(5);
  const auto c = make_scene(Eigen::Isometry3d::Identity(), 4, 0.0, 0.0, rng);
  so::MotionEstimator est;
  EXPECT_FALSE(est.estimate(camera(), c).success);
  EXPECT_FALSE(est.estimate(camera(), {}).success);
  so::MotionEstimatorOptions bad;
  bad.inlier_threshold_px = 0;
  EXPECT_THROW(so::MotionEstimator{bad}, std::invalid_argument);
}
