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

RelativeErrorResult relative_translation_error(const Trajectory& est, const Trajectory& gt, double segment_m,
                                               double max_dt) {
  RelativeErrorResult r;
  r.segment_m = segment_m;
  const auto pairs = associate(est, gt, max_dt);
  if (pairs.size() < 2 || !(segment_m > 0)) return r;
  std::vector<double> dist(pairs.size(), 0.0);  // ground-truth path length along the pairs
  for (size_t k = 1; k < pairs.size(); ++k)
    dist[k] = dist[k - 1] + (gt[pairs[k].second].T_world_body.translation() -
                             gt[pairs[k - 1].second].T_world_body.translation()).norm();
  std::vector<double> errors;
  double rot_sum = 0;
  size_t j = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    j = std::max(j, i);
    while (j < pairs.size() && dist[j] - dist[i] < segment_m) ++j;
    if (j >= pairs.size()) break;
    const Eigen::Isometry3d rel_e = est[pairs[i].first].T_world_body.inverse() * est[pairs[j].first].T_world_body;
    const Eigen::Isometry3d rel_g = gt[pairs[i].second].T_world_body.inverse() * gt[pairs[j].second].T_world_body;
    const double len = dist[j] - dist[i];
    errors.push_back(100.0 * (rel_e.translation() - rel_g.translation()).norm() / len);
    rot_sum += Eigen::AngleAxisd(rel_g.linear().transpose() * rel_e.linear()).angle() * 180.0 / M_PI / len;
  }
  r.segments = errors.size();
  if (errors.empty()) return r;
  double s = 0;
  for (double e : errors) s += e;
  r.mean_percent = s / double(errors.size());
  r.rotation_deg_per_m = rot_sum / double(errors.size());
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  r.median_percent = errors[errors.size() / 2];
  return r;
}

}  // namespace kestrel::stereo_odometry
