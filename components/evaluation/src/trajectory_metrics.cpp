#include "kestrel/evaluation/trajectory_metrics.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <fstream>
#include <sstream>
#include <string>

#include "kestrel/common/error.h"

namespace kestrel::evaluation {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

double rotation_angle(const Eigen::Matrix3d& R) {
  // acos of the clamped trace formula; stable enough for metrics reported in degrees.
  const double c = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
  return std::acos(c);
}

std::vector<double> accumulated_distances(const Trajectory& trajectory) {
  std::vector<double> d(trajectory.size(), 0.0);
  for (size_t i = 1; i < trajectory.size(); ++i)
    d[i] = d[i - 1] +
           (trajectory[i].T_world_body.translation() - trajectory[i - 1].T_world_body.translation()).norm();
  return d;
}

void require_same_size(const Trajectory& ref, const Trajectory& est) {
  if (ref.size() != est.size())
    throw std::invalid_argument("trajectories are not associated (" + std::to_string(ref.size()) + " vs " +
                                std::to_string(est.size()) + " poses)");
  if (ref.empty()) throw std::invalid_argument("empty trajectory");
}

}  // namespace

ErrorStats compute_stats(const std::vector<double>& errors) {
  ErrorStats s;
  s.count = errors.size();
  if (errors.empty()) return s;
  std::vector<double> sorted = errors;
  std::sort(sorted.begin(), sorted.end());
  const size_t n = sorted.size();
  s.min = sorted.front();
  s.max = sorted.back();
  s.median = (n % 2 == 1) ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
  double sum = 0, sse = 0;
  for (double e : errors) {
    sum += e;
    sse += e * e;
  }
  s.sse = sse;
  s.mean = sum / n;
  s.rmse = std::sqrt(sse / n);
  double var = 0;
  for (double e : errors) var += (e - s.mean) * (e - s.mean);
  s.std = std::sqrt(var / n);
  return s;
}

Alignment parse_alignment(const std::string& name) {
  if (name == "none") return Alignment::kNone;
  if (name == "se3") return Alignment::kSe3;
  if (name == "sim3") return Alignment::kSim3;
  throw std::invalid_argument("unknown alignment '" + name + "' (none|se3|sim3)");
}

DeltaUnit parse_delta_unit(const std::string& name) {
  if (name == "m") return DeltaUnit::kMeters;
  if (name == "frames" || name == "f") return DeltaUnit::kFrames;
  throw std::invalid_argument("unknown delta unit '" + name + "' (m|frames)");
}

AssociatedTrajectories associate(const Trajectory& ref, const Trajectory& est, const AssociationOptions& options) {
  AssociatedTrajectories out;
  if (options.by_index) {
    const size_t n = std::min(ref.size(), est.size());
    out.ref.assign(ref.begin(), ref.begin() + n);
    out.est.assign(est.begin(), est.begin() + n);
  } else {
    const bool ref_longer = ref.size() >= est.size();
    const Trajectory& longer = ref_longer ? ref : est;
    const Trajectory& shorter = ref_longer ? est : ref;
    std::vector<double> stamps(longer.size());
    for (size_t i = 0; i < longer.size(); ++i) stamps[i] = longer[i].t;
    if (!std::is_sorted(stamps.begin(), stamps.end()))
      throw std::invalid_argument("trajectory stamps are not sorted in time");
    for (const auto& p : shorter) {
      auto it = std::lower_bound(stamps.begin(), stamps.end(), p.t);
      size_t best = stamps.size();
      double best_diff = std::numeric_limits<double>::infinity();
      for (auto cand : {it, it == stamps.begin() ? it : it - 1}) {
        if (cand == stamps.end()) continue;
        const double diff = std::abs(*cand - p.t);
        if (diff < best_diff) {
          best_diff = diff;
          best = static_cast<size_t>(cand - stamps.begin());
        }
      }
      if (best == stamps.size() || best_diff > options.max_time_diff) continue;
      if (ref_longer) {
        out.ref.push_back(longer[best]);
        out.est.push_back(p);
      } else {
        out.ref.push_back(p);
        out.est.push_back(longer[best]);
      }
    }
  }
  if (out.ref.empty())
    throw std::invalid_argument("no poses could be associated (check --format and the time stamps)");
  return out;
}

Similarity3 umeyama_alignment(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                              bool with_scale) {
  if (src.size() != dst.size()) throw std::invalid_argument("umeyama: point sets differ in size");
  if (src.size() < 2) throw std::invalid_argument("umeyama: need at least 2 points");
  const double n = static_cast<double>(src.size());
  Eigen::Vector3d mean_src = Eigen::Vector3d::Zero(), mean_dst = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    mean_src += src[i];
    mean_dst += dst[i];
  }
  mean_src /= n;
  mean_dst /= n;
  double var_src = 0;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    const Eigen::Vector3d a = src[i] - mean_src;
    const Eigen::Vector3d b = dst[i] - mean_dst;
    var_src += a.squaredNorm();
    cov += b * a.transpose();
  }
  var_src /= n;
  cov /= n;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  Similarity3 out;
  out.R = svd.matrixU() * S * svd.matrixV().transpose();
  out.scale = with_scale ? (svd.singularValues().asDiagonal() * S).trace() / var_src : 1.0;
  out.t = mean_dst - out.scale * out.R * mean_src;
  return out;
}

Trajectory transform_trajectory(const Trajectory& trajectory, const Similarity3& S) {
  Trajectory out = trajectory;
  for (auto& p : out) {
    p.T_world_body.translation() = S.scale * S.R * p.T_world_body.translation() + S.t;
    p.T_world_body.linear() = S.R * p.T_world_body.linear();
  }
  return out;
}

ApeResult compute_ape(const Trajectory& ref, const Trajectory& est, Alignment alignment) {
  require_same_size(ref, est);
  ApeResult r;
  if (alignment != Alignment::kNone) {
    std::vector<Eigen::Vector3d> src, dst;
    src.reserve(est.size());
    dst.reserve(ref.size());
    for (size_t i = 0; i < est.size(); ++i) {
      src.push_back(est[i].T_world_body.translation());
      dst.push_back(ref[i].T_world_body.translation());
    }
    r.alignment = umeyama_alignment(src, dst, alignment == Alignment::kSim3);
  }
  r.est_aligned = transform_trajectory(est, r.alignment);
  std::vector<double> rot;
  r.translation_errors.reserve(ref.size());
  for (size_t i = 0; i < ref.size(); ++i) {
    const auto& Q = ref[i].T_world_body;
    const auto& P = r.est_aligned[i].T_world_body;
    r.translation_errors.push_back((Q.translation() - P.translation()).norm());
    rot.push_back(rotation_angle(Q.linear().transpose() * P.linear()) * kRadToDeg);
  }
  r.translation = compute_stats(r.translation_errors);
  r.rotation_deg = compute_stats(rot);
  return r;
}

RpeResult compute_rpe(const Trajectory& ref, const Trajectory& est, const RpeOptions& options) {
  require_same_size(ref, est);
  if (!(options.delta > 0)) throw std::invalid_argument("RPE delta must be > 0");
  RpeResult r;
  const size_t n = est.size();
  if (options.unit == DeltaUnit::kFrames) {
    const size_t step = static_cast<size_t>(std::llround(options.delta));
    if (step == 0) throw std::invalid_argument("RPE frame delta must be >= 1");
    if (options.all_pairs) {
      for (size_t i = 0; i + step < n; ++i) r.pairs.emplace_back(i, i + step);
    } else {
      for (size_t i = 0; i + step < n; i += step) r.pairs.emplace_back(i, i + step);
    }
  } else {
    if (options.all_pairs) {
      const std::vector<double> dist = accumulated_distances(est);
      const double tol = options.tolerance >= 0 ? options.tolerance : 0.01 * options.delta;
      for (size_t i = 0; i < n; ++i) {
        for (size_t j = i + 1; j < n; ++j) {
          if (std::abs(dist[j] - dist[i] - options.delta) < tol) {
            r.pairs.emplace_back(i, j);
            break;
          }
          if (dist[j] - dist[i] > options.delta + tol) break;
        }
      }
    } else {
      std::vector<size_t> marks;
      double since_mark = 0;
      for (size_t i = 1; i < n; ++i) {
        since_mark +=
            (est[i].T_world_body.translation() - est[i - 1].T_world_body.translation()).norm();
        if (since_mark >= options.delta) {
          marks.push_back(i);
          since_mark = 0;
        }
      }
      for (size_t k = 1; k < marks.size(); ++k) r.pairs.emplace_back(marks[k - 1], marks[k]);
    }
  }
  std::vector<double> te, re;
  for (const auto& [i, j] : r.pairs) {
    const Eigen::Isometry3d dq = ref[i].T_world_body.inverse() * ref[j].T_world_body;
    const Eigen::Isometry3d dp = est[i].T_world_body.inverse() * est[j].T_world_body;
    const Eigen::Isometry3d E = dq.inverse() * dp;
    te.push_back(E.translation().norm());
    re.push_back(rotation_angle(E.linear()) * kRadToDeg);
  }
  r.translation = compute_stats(te);
  r.rotation_deg = compute_stats(re);
  return r;
}

KittiSegmentResult compute_kitti_segments(const Trajectory& ref, const Trajectory& est, size_t step) {
  require_same_size(ref, est);
  static const double kLengths[] = {100, 200, 300, 400, 500, 600, 700, 800};
  const std::vector<double> dist = accumulated_distances(ref);
  KittiSegmentResult r;
  double t_sum = 0, r_sum = 0;
  if (step == 0) step = 1;
  for (size_t first = 0; first < ref.size(); first += step) {
    for (double len : kLengths) {
      size_t last = first;
      while (last < dist.size() && dist[last] <= dist[first] + len) ++last;
      if (last >= dist.size()) continue;
      const Eigen::Isometry3d dgt = ref[first].T_world_body.inverse() * ref[last].T_world_body;
      const Eigen::Isometry3d dest = est[first].T_world_body.inverse() * est[last].T_world_body;
      const Eigen::Isometry3d err = dest.inverse() * dgt;
      t_sum += err.translation().norm() / len;
      r_sum += rotation_angle(err.linear()) / len;
      ++r.segments;
    }
  }
  if (r.segments > 0) {
    r.t_err_percent = 100.0 * t_sum / r.segments;
    r.r_err_deg_per_m = kRadToDeg * r_sum / r.segments;
  }
  return r;
}

Trajectory read_kitti_raw(const std::string& path) {
  std::ifstream file(path);
  if (!file.is_open()) throw InputError(path, "", "KITTI pose file cannot be opened");
  Trajectory out;
  std::vector<std::string> rows;
  for (std::string text; std::getline(file, text);) rows.push_back(std::move(text));
  for (size_t row = 0; row < rows.size(); ++row) {
    const int lineno = static_cast<int>(row) + 1;
    const std::string& line = rows[row];
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[line.find_first_not_of(" \t\r")] == '#')
      continue;
    std::istringstream ss(line);
    std::vector<double> v;
    std::string tok;
    while (ss >> tok) {
      char* end = nullptr;
      const double x = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0') throw InputError(path, "row", "'" + tok + "' is not a number", lineno);
      if (!std::isfinite(x)) throw InputError(path, "row", "non-finite value", lineno);
      v.push_back(x);
    }
    if (v.size() != 12)
      throw InputError(path, "row", "KITTI rows need 12 columns (3x4 row-major), got " + std::to_string(v.size()),
                       lineno);
    StampedPose p;
    p.t = static_cast<double>(out.size());
    Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = v[4 * r + c];
    const double det = M.topLeftCorner<3, 3>().determinant();
    if (std::abs(det - 1.0) > 1e-2) throw InputError(path, "rotation", "3x3 block is not a rotation", lineno);
    p.T_world_body.matrix() = M;
    out.push_back(p);
  }
  return out;
}

Trajectory read_for_evaluation(const std::string& path, TrajectoryFormat format) {
  return format == TrajectoryFormat::kKitti ? read_kitti_raw(path) : read_trajectory(path, format);
}

double path_length(const Trajectory& trajectory) {
  const auto d = accumulated_distances(trajectory);
  return d.empty() ? 0.0 : d.back();
}

}  // namespace kestrel::evaluation
