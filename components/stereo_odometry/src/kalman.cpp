// Constant-acceleration Kalman filter, one independent [v, a] block per velocity axis.
#include "kestrel/stereo_odometry/kalman.h"

#include <stdexcept>

namespace kestrel::stereo_odometry {

ConstantAccelerationKalman::ConstantAccelerationKalman(KalmanOptions options) : options_(options) {
  if (!(options_.linear_jerk > 0) || !(options_.angular_jerk > 0) || !(options_.initial_velocity_var > 0) ||
      !(options_.initial_accel_var > 0))
    throw std::invalid_argument("KalmanOptions: all noise terms must be > 0");
  reset();
}

void ConstantAccelerationKalman::reset() {
  x_.setZero();
  for (int k = 0; k < 6; ++k) P_.row(k) << options_.initial_velocity_var, 0, 0, options_.initial_accel_var;
  initialized_ = false;
}

void ConstantAccelerationKalman::predict(double dt) {
  if (!(dt >= 0)) throw std::invalid_argument("Kalman predict: dt must be >= 0");
  for (int k = 0; k < 6; ++k) {
    const double q = k < 3 ? options_.linear_jerk : options_.angular_jerk;
    const double pvv = P_(k, 0), pva = P_(k, 1), paa = P_(k, 3);
    x_(k, 0) += dt * x_(k, 1);
    // P <- F P F^T + Q, F = [1 dt; 0 1], Q = q [dt^3/3 dt^2/2; dt^2/2 dt]
    const double nvv = pvv + 2 * dt * pva + dt * dt * paa + q * dt * dt * dt / 3;
    const double nva = pva + dt * paa + q * dt * dt / 2;
    const double naa = paa + q * dt;
    P_.row(k) << nvv, nva, nva, naa;
  }
}

void ConstantAccelerationKalman::update(const Vector6& z, const Vector6& variance) { update_mean(z, variance, 0.0); }

void ConstantAccelerationKalman::update_mean(const Vector6& z, const Vector6& variance, double span_s) {
  if (!(span_s >= 0)) throw std::invalid_argument("Kalman update: span must be >= 0");
  const double h = -0.5 * span_s;  // measurement row H = [1 h]
  for (int k = 0; k < 6; ++k) {
    if (!(variance[k] > 0)) throw std::invalid_argument("Kalman update: variance must be > 0");
    if (!initialized_) {
      x_(k, 0) = z[k];
      x_(k, 1) = 0;
      P_.row(k) << variance[k], 0, 0, options_.initial_accel_var;
      continue;
    }
    const double pvv = P_(k, 0), pva = P_(k, 1), paa = P_(k, 3);
    const double hp_v = pvv + h * pva, hp_a = pva + h * paa;  // H P
    const double s = hp_v + h * hp_a + variance[k];            // H P H^T + r
    const double kv = hp_v / s, ka = hp_a / s;
    const double innovation = z[k] - (x_(k, 0) + h * x_(k, 1));
    x_(k, 0) += kv * innovation;
    x_(k, 1) += ka * innovation;
    // P <- P - K (H P)
    const double nvv = pvv - kv * hp_v, nva = pva - kv * hp_a, naa = paa - ka * hp_a;
    P_.row(k) << nvv, nva, nva, naa;
  }
  initialized_ = true;
}

ConstantAccelerationKalman::Vector6 ConstantAccelerationKalman::velocity() const { return x_.col(0); }
ConstantAccelerationKalman::Vector6 ConstantAccelerationKalman::mean_velocity_over_last(double span_s) const {
  return x_.col(0) - 0.5 * span_s * x_.col(1);
}
ConstantAccelerationKalman::Vector6 ConstantAccelerationKalman::acceleration() const { return x_.col(1); }
ConstantAccelerationKalman::Vector6 ConstantAccelerationKalman::velocity_variance() const { return P_.col(0); }

}  // namespace kestrel::stereo_odometry
