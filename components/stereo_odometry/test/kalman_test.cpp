// Constant-acceleration Kalman filter behaviour.
#include <gtest/gtest.h>

#include <random>

#include "kestrel/stereo_odometry/kalman.h"

namespace so = kestrel::stereo_odometry;
using V6 = so::ConstantAccelerationKalman::Vector6;

TEST(Kalman, ConvergesToConstantVelocityAndReducesNoise) {
  so::ConstantAccelerationKalman kf;
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0, 0.1);
  V6 truth;
  truth << 1.0, -0.5, 0.2, 0.1, 0.0, -0.3;
  double raw_err = 0, filt_err = 0;
  for (int k = 0; k < 200; ++k) {
    kf.predict(0.05);
    V6 z = truth;
    for (int i = 0; i < 6; ++i) z[i] += noise(rng);
    kf.update(z, V6::Constant(0.01));
    if (k >= 100) {
      raw_err += (z - truth).squaredNorm();
      filt_err += (kf.velocity() - truth).squaredNorm();
    }
  }
  EXPECT_LT((kf.velocity() - truth).norm(), 0.3);  // 6 axes, measurement sigma 0.1 each
  EXPECT_LT(filt_err, 0.6 * raw_err) << "the filter must smooth the measurements";
  EXPECT_LT(kf.velocity_variance().maxCoeff(), 0.01);
}

TEST(Kalman, TracksAccelerationAndPredicts) {
  so::ConstantAccelerationKalman kf;
  const double a = 2.0, dt = 0.05;
  for (int k = 0; k < 100; ++k) {
    kf.predict(dt);
    kf.update(V6::Constant(a * k * dt), V6::Constant(1e-4));
  }
  EXPECT_NEAR(kf.acceleration()[0], a, 0.05);
  const double v_before = kf.velocity()[0];
  const double var_before = kf.velocity_variance()[0];
  kf.predict(0.5);
  EXPECT_NEAR(kf.velocity()[0], v_before + a * 0.5, 0.05);
  EXPECT_GT(kf.velocity_variance()[0], var_before) << "prediction must grow the uncertainty";
}

TEST(Kalman, ResetAndBadInput) {
  so::ConstantAccelerationKalman kf;
  EXPECT_FALSE(kf.initialized());
  kf.update(V6::Constant(3.0), V6::Constant(0.1));
  EXPECT_TRUE(kf.initialized());
  EXPECT_DOUBLE_EQ(kf.velocity()[2], 3.0) << "first measurement initialises the state";
  kf.reset();
  EXPECT_FALSE(kf.initialized());
  EXPECT_DOUBLE_EQ(kf.velocity()[2], 0.0);
  EXPECT_THROW(kf.predict(-1), std::invalid_argument);
  EXPECT_THROW(kf.update(V6::Zero(), V6::Zero()), std::invalid_argument);
  so::KalmanOptions bad;
  bad.linear_jerk = 0;
  EXPECT_THROW(so::ConstantAccelerationKalman{bad}, std::invalid_argument);
}

// A motion measured across lost frames gives the mean velocity over the gap. Fused as the
// current velocity it lags by a * gap / 2 while accelerating; update_mean() models the mean.
TEST(Kalman, MeanVelocityOverAGapDoesNotLag) {
  const double a = 2.0, dt = 0.05, gap = 0.4;
  auto tracked = [&] {
    so::ConstantAccelerationKalman kf;
    for (int k = 0; k < 100; ++k) {
      kf.predict(dt);
      kf.update(V6::Constant(a * k * dt), V6::Constant(1e-4));
    }
    for (int k = 0; k < 8; ++k) kf.predict(dt);  // the lost frames: predictions only
    return kf;
  };
  const double t = 99 * dt + gap;
  const V6 mean_over_gap = V6::Constant(a * (t - gap / 2));
  EXPECT_NEAR(tracked().mean_velocity_over_last(gap)[0], mean_over_gap[0], 0.02) << "prior: mean of the gap";

  so::ConstantAccelerationKalman as_mean = tracked(), as_current = tracked();
  as_mean.update_mean(mean_over_gap, V6::Constant(1e-4), gap);
  as_current.update(mean_over_gap, V6::Constant(1e-4));
  EXPECT_NEAR(as_mean.velocity()[0], a * t, 0.02);
  EXPECT_NEAR(as_mean.acceleration()[0], a, 0.1);
  EXPECT_GT(std::abs(as_current.velocity()[0] - a * t), 0.2) << "the lag update_mean removes";
  EXPECT_THROW(as_mean.update_mean(V6::Zero(), V6::Constant(1e-4), -0.1), std::invalid_argument);
}
