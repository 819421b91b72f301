// Constant-acceleration Kalman filter on the 6-D body velocity (thesis eq. 4.29/4.30).
//
// Each axis k of (vx, vy, vz, wx, wy, wz) has state [v_k, a_k] with
//   v <- v + a dt,  a <- a   (process noise: white jerk of spectral density q_k)
// and measurement z_k = v_k + noise (variance r_k). Axes are independent (block-diagonal),
// which keeps the filter cheap and matches libviso2's use of the filter as a smoother and
// motion prior. Units: m/s, rad/s (and per second for accelerations).
#pragma once

#include <Eigen/Core>

namespace kestrel::stereo_odometry {

struct KalmanOptions {
  double linear_jerk = 20.0;    ///< q for linear axes, (m/s^3)^2 * s
  double angular_jerk = 20.0;   ///< q for angular axes, (rad/s^3)^2 * s
  double initial_velocity_var = 1.0;
  double initial_accel_var = 10.0;
};

class ConstantAccelerationKalman {
 public:
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  explicit ConstantAccelerationKalman(KalmanOptions options = {});

  void reset();
  /// Propagates by dt seconds (dt >= 0).
  void predict(double dt);
  /// Fuses a velocity measurement with per-axis variance.
  void update(const Vector6& measured_velocity, const Vector6& variance);
  /// Fuses the mean velocity over the last `span_s` seconds (a motion measured across lost
  /// frames): under constant acceleration that mean is v - a span/2, not v, so fusing it as
  /// update() would lag the velocity by a span/2.
  void update_mean(const Vector6& mean_velocity, const Vector6& variance, double span_s);

  Vector6 velocity() const;
  /// The mean velocity over the last `span_s` seconds, v - a span/2: the motion prior across a
  /// gap, once predict() has reached its end.
  Vector6 mean_velocity_over_last(double span_s) const;
  Vector6 acceleration() const;
  Vector6 velocity_variance() const;
  bool initialized() const { return initialized_; }

 private:
  KalmanOptions options_;
  Eigen::Matrix<double, 6, 2> x_;    // per axis [v, a]
  Eigen::Matrix<double, 6, 4> P_;    // per axis 2x2 covariance, row-major (pvv, pva, pav, paa)
  bool initialized_ = false;
};

}  // namespace kestrel::stereo_odometry
