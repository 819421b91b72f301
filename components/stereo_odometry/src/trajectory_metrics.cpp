// Association, Umeyama alignment and ATE (see trajectory_metrics.h).
#include "kestrel/stereo_odometry/trajectory_metrics.h"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>

namespace kestrel::stereo_odometry {

std::vector<std::pair<size_t, size_t>> associate(const Trajectory& est, const Trajectory& gt, double max_dt) {
  std::vector<std::pair<size_t, size_t>> out;
  size_t j = 0;
  for (size_t i = 0; i < est.size() && !gt.empty(); ++i) {
    while (j + 1 < gt.size() && std::fabs(gt[j + 1].t - est[i].t) <= std::fabs(gt[j].t - est[i].t)) ++j;
    if (std::fabs(gt[j].t - est[i].t) <= max_dt) out.emplace_back(i, j);
  }
  return out;
}

Eigen::Isometry3d umeyama_se3(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const size_t n = std::min(from.size(), to.size());
  if (n < 3) return T;
  Eigen::Vector3d mf = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    mf += from[i];
    mt += to[i];
  }
  mf /= double(n);
  mt /= double(n);
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) S += (to[i] - mt) * (from[i] - mf).transpose();
  S /= double(n);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) D(2, 2) = -1;
  T.linear() = svd.matrixU() * D * svd.matrixV().transpose();
  T.translation() = mt - T.linear() * mf;
  return T;
}

AteResult absolute_trajectory_error(const Trajectory& est, const Trajectory& gt, double max_dt) {
  AteResult r;
  const auto pairs = associate(est, gt, max_dt);
  r.pairs = pairs.size();
  if (pairs.empty()) return r;
  std::vector<Eigen::Vector3d> a, b;
  for (const auto& [i, j] : pairs) {
    a.push_back(est[i].T_world_body.translation());
    b.push_back(gt[j].T_world_body.translation());
  }
  const Eigen::Isometry3d T = umeyama_se3(a, b);
  double s = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    const double e = (T * a[k] - b[k]).norm();
    s += e * e;
    r.max_m = std::max(r.max_m, e);
    r.max_excursion_m = std::max(r.max_excursion_m, (a[k] - a[0]).norm());
  }
  r.rmse_m = std::sqrt(s / double(a.size()));
  r.estimate_travel_m = (a.back() - a.front()).norm();
  r.groundtruth_travel_m = (b.back() - b.front()).norm();
  return r;
}

}  // namespace kestrel::stereo_odometry
