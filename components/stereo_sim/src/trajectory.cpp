#include "kestrel/stereo_sim/trajectory.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace kestrel::sim {

Eigen::Isometry3d pose_from_xyz_ypr(const Eigen::Vector3d& p, double yaw, double pitch, double roll) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = p;
  return T;
}

ScriptedTrajectory::ScriptedTrajectory(TrajectorySpec spec) : spec_(std::move(spec)) {
  if (spec_.waypoints.size() < 2) throw std::invalid_argument("trajectory needs at least 2 waypoints");
  if (!(spec_.speed > 0.0) || !std::isfinite(spec_.speed)) throw std::invalid_argument("trajectory speed must be > 0");
  if (spec_.yaw_mode == YawMode::kWaypoint && spec_.yaws.size() != spec_.waypoints.size())
    throw std::invalid_argument("trajectory yaw list must have one value per waypoint");
  points_ = spec_.waypoints;
  std::vector<double> yaws = spec_.yaws;
  if (spec_.loop) {
    points_.push_back(points_.front());
    if (!yaws.empty()) yaws.push_back(yaws.front());
  }
  // Unwrap yaw so interpolation takes the short way round.
  for (size_t i = 1; i < yaws.size(); ++i) {
    double d = std::remainder(yaws[i] - yaws[i - 1], 2.0 * M_PI);
    yaws[i] = yaws[i - 1] + d;
  }
  const size_t n = points_.size();
  knots_.assign(n, 0.0);
  for (size_t i = 1; i < n; ++i) {
    const double len = (points_[i] - points_[i - 1]).norm();
    if (len < 1e-6) throw std::invalid_argument("trajectory has coincident consecutive waypoints");
    knots_[i] = knots_[i - 1] + len / spec_.speed;
  }
  const double T = knots_.back();
  const auto tangent = [&](const auto& values, size_t i, auto zero) {
    if (i > 0 && i + 1 < n) return decltype(zero)((values[i + 1] - values[i - 1]) / (knots_[i + 1] - knots_[i - 1]));
    if (!spec_.loop) return zero;
    // Closed loop: neighbours across the seam.
    const double dt = (knots_[1] - knots_[0]) + (T - knots_[n - 2]);
    return decltype(zero)((values[1] - values[n - 2]) / dt);
  };
  tangents_.resize(n);
  for (size_t i = 0; i < n; ++i) tangents_[i] = tangent(points_, i, Eigen::Vector3d::Zero().eval());
  if (!yaws.empty()) {
    yaw_points_ = yaws;
    yaw_tangents_.resize(n);
    // Loop yaw seam: the last value is first + k*2pi after unwrapping; use a consistent
    // difference so the tangent across the seam is continuous.
    for (size_t i = 0; i < n; ++i) {
      if (i > 0 && i + 1 < n) {
        yaw_tangents_[i] = (yaws[i + 1] - yaws[i - 1]) / (knots_[i + 1] - knots_[i - 1]);
      } else if (spec_.loop) {
        const double dt = (knots_[1] - knots_[0]) + (T - knots_[n - 2]);
        const double offset = yaws[n - 1] - yaws[0];
        yaw_tangents_[i] = (yaws[1] - (yaws[n - 2] - offset)) / dt;
      } else {
        yaw_tangents_[i] = 0.0;
      }
    }
  }
}

int ScriptedTrajectory::segment(double t, double* s, double* h) const {
  t = std::clamp(t, 0.0, knots_.back());
  const auto it = std::upper_bound(knots_.begin(), knots_.end(), t);
  int i = static_cast<int>(it - knots_.begin()) - 1;
  i = std::clamp(i, 0, static_cast<int>(knots_.size()) - 2);
  *h = knots_[i + 1] - knots_[i];
  *s = (t - knots_[i]) / *h;
  return i;
}

Eigen::Vector3d ScriptedTrajectory::position(double t) const {
  double s, h;
  const int i = segment(t, &s, &h);
  const double s2 = s * s, s3 = s2 * s;
  return (2 * s3 - 3 * s2 + 1) * points_[i] + (s3 - 2 * s2 + s) * h * tangents_[i] +
         (-2 * s3 + 3 * s2) * points_[i + 1] + (s3 - s2) * h * tangents_[i + 1];
}

Eigen::Vector3d ScriptedTrajectory::velocity(double t) const {
  double s, h;
  const int i = segment(t, &s, &h);
  const double s2 = s * s;
  return ((6 * s2 - 6 * s) * points_[i] + (3 * s2 - 4 * s + 1) * h * tangents_[i] +
          (-6 * s2 + 6 * s) * points_[i + 1] + (3 * s2 - 2 * s) * h * tangents_[i + 1]) /
         h;
}

double ScriptedTrajectory::yaw(double t) const {
  if (spec_.yaw_mode == YawMode::kWaypoint) {
    double s, h;
    const int i = segment(t, &s, &h);
    const double s2 = s * s, s3 = s2 * s;
    const double y = (2 * s3 - 3 * s2 + 1) * yaw_points_[i] + (s3 - 2 * s2 + s) * h * yaw_tangents_[i] +
                     (-2 * s3 + 3 * s2) * yaw_points_[i + 1] + (s3 - s2) * h * yaw_tangents_[i + 1];
    return std::remainder(y, 2.0 * M_PI);
  }
  // Direction of motion; at rest (open path ends) look along the nearby motion.
  Eigen::Vector3d v = velocity(t);
  const double T = duration();
  for (double probe = 1e-3; v.head<2>().norm() < 1e-6 && probe < T; probe *= 4.0)
    v = velocity(t < 0.5 * T ? std::min(T, t + probe) : std::max(0.0, t - probe));
  if (v.head<2>().norm() < 1e-9) return 0.0;
  return std::atan2(v.y(), v.x());
}

Eigen::Isometry3d ScriptedTrajectory::pose(double t) const {
  return pose_from_xyz_ypr(position(t), yaw(t), spec_.pitch, 0.0);
}

Trajectory ScriptedTrajectory::sample(double rate_hz, double max_duration) const {
  if (!(rate_hz > 0.0)) throw std::invalid_argument("sample rate must be > 0");
  const double end = max_duration > 0.0 ? std::min(max_duration, duration()) : duration();
  Trajectory out;
  for (long k = 0;; ++k) {
    const double t = k / rate_hz;
    if (t > end + 1e-9) break;
    out.push_back({t, pose(t)});
  }
  return out;
}

double ScriptedTrajectory::length() const {
  double len = 0.0;
  Eigen::Vector3d prev = position(0.0);
  const double step = 0.01 / spec_.speed;
  for (double t = step; t < duration() + step; t += step) {
    const Eigen::Vector3d p = position(std::min(t, duration()));
    len += (p - prev).norm();
    prev = p;
  }
  return len;
}

}  // namespace kestrel::sim
