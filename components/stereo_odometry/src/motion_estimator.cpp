// RANSAC + Gauss-Newton/LM stereo motion estimation (see motion_estimator.h).
#include "kestrel/stereo_odometry/motion_estimator.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace kestrel::stereo_odometry {

bool project_stereo(const StereoCamera& cam, const Eigen::Isometry3d& T, const Eigen::Vector3d& X,
                    Eigen::Vector4d* uv, Eigen::Matrix<double, 4, 6>* J) {
  const Eigen::Vector3d P = T * X;
  if (!(P.z() > 1e-6)) return false;
  const double iz = 1.0 / P.z();
  const double xl = P.x() * iz, y = P.y() * iz, xr = (P.x() - cam.baseline) * iz;
  (*uv) << cam.fx * xl + cam.cx, cam.fy * y + cam.cy, cam.fx * xr + cam.cx, cam.fy * y + cam.cy;
  if (J) {
    // d(uv)/dP (4x3), then dP/d(delta) = [I | -[P]x].
    Eigen::Matrix<double, 4, 3> A;
    A << cam.fx * iz, 0, -cam.fx * xl * iz,
         0, cam.fy * iz, -cam.fy * y * iz,
         cam.fx * iz, 0, -cam.fx * xr * iz,
         0, cam.fy * iz, -cam.fy * y * iz;
    Eigen::Matrix3d skew;
    skew << 0, -P.z(), P.y(), P.z(), 0, -P.x(), -P.y(), P.x(), 0;
    J->leftCols<3>() = A;
    J->rightCols<3>() = -A * skew;
  }
  return true;
}

Eigen::Isometry3d apply_delta(const Eigen::Matrix<double, 6, 1>& delta, const Eigen::Isometry3d& T) {
  const Eigen::Vector3d phi = delta.tail<3>();
  const double angle = phi.norm();
  const Eigen::Matrix3d R = angle > 1e-12 ? Eigen::AngleAxisd(angle, phi / angle).toRotationMatrix()
                                          : Eigen::Matrix3d::Identity();
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = R * T.linear();
  out.translation() = R * T.translation() + delta.head<3>();
  return out;
}

namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Sum of squared residuals, normal matrix and gradient over `use`.
double accumulate(const StereoCamera& cam, const std::vector<StereoCorrespondence>& c, const std::vector<int>& use,
                  const Eigen::Isometry3d& T, Matrix6d* H, Vector6d* g) {
  double cost = 0;
  if (H) H->setZero();
  if (g) g->setZero();
  Eigen::Vector4d uv;
  Eigen::Matrix<double, 4, 6> J;
  for (int i : use) {
    if (!project_stereo(cam, T, c[i].X_prev, &uv, H ? &J : nullptr)) {
      cost += 1e6;  // behind the camera: a large constant keeps LM away
      continue;
    }
    const Eigen::Vector4d r(uv[0] - c[i].left_cur.x(), uv[1] - c[i].left_cur.y(), uv[2] - c[i].right_cur.x(),
                            uv[3] - c[i].right_cur.y());
    cost += r.squaredNorm();
    if (H) {
      H->noalias() += J.transpose() * J;
      g->noalias() += J.transpose() * r;
    }
  }
  return cost;
}

bool is_inlier(const StereoCamera& cam, const StereoCorrespondence& c, const Eigen::Isometry3d& T, double thr2,
               double* err2) {
  Eigen::Vector4d uv;
  if (!project_stereo(cam, T, c.X_prev, &uv)) return false;
  const double el = (uv.head<2>() - c.left_cur).squaredNorm();
  const double er = (uv.tail<2>() - c.right_cur).squaredNorm();
  *err2 = el + er;
  return el <= thr2 && er <= thr2;
}

}  // namespace

double refine_motion(const StereoCamera& cam, const std::vector<StereoCorrespondence>& c, const std::vector<int>& use,
                     int iterations, Eigen::Isometry3d* T, Eigen::Matrix<double, 6, 6>* normal) {
  Matrix6d H;
  Vector6d g;
  double cost = accumulate(cam, c, use, *T, &H, &g);
  double lambda = 1e-4;
  for (int it = 0; it < iterations; ++it) {
    Matrix6d A = H;
    A.diagonal() += lambda * H.diagonal().cwiseMax(1e-9);
    const Vector6d delta = A.ldlt().solve(-g);
    if (!delta.allFinite()) break;
    const Eigen::Isometry3d candidate = apply_delta(delta, *T);
    Matrix6d Hc;
    Vector6d gc;
    const double cc = accumulate(cam, c, use, candidate, &Hc, &gc);
    if (cc < cost) {
      const bool converged = (cost - cc) < 1e-10 * (1 + cost) || delta.norm() < 1e-10;
      *T = candidate;
      cost = cc;
      H = Hc;
      g = gc;
      lambda = std::max(1e-9, lambda * 0.1);
      if (converged) break;
    } else {
      lambda *= 10;
      if (lambda > 1e8) break;
    }
  }
  if (normal) *normal = H;
  return cost;
}

MotionEstimator::MotionEstimator(MotionEstimatorOptions options) : options_(options) {
  if (options_.ransac_iterations < 1 || !(options_.inlier_threshold_px > 0) || options_.min_correspondences < 3 ||
      !(options_.ransac_confidence > 0 && options_.ransac_confidence < 1) || options_.gauss_newton_iterations < 1)
    throw std::invalid_argument("MotionEstimatorOptions: iterations >= 1, threshold > 0, min_correspondences >= 3, "
                                "0 < confidence < 1 required");
}

MotionEstimate MotionEstimator::estimate(const StereoCamera& cam, const std::vector<StereoCorrespondence>& c,
                                         const Eigen::Isometry3d& prior) {
  MotionEstimate out;
  const int n = int(c.size());
  out.inliers.assign(n, false);
  if (n < options_.min_correspondences) return out;
  std::mt19937 rng(options_.seed + 7919u * calls_++);
  const double thr2 = options_.inlier_threshold_px * options_.inlier_threshold_px;

  auto score = [&](const Eigen::Isometry3d& T, std::vector<int>* inl, double* err) {
    inl->clear();
    *err = 0;
    for (int i = 0; i < n; ++i) {
      double e2;
      if (is_inlier(cam, c[i], T, thr2, &e2)) {
        inl->push_back(i);
        *err += e2;
      }
    }
  };
  std::vector<int> best_inl, inl;
  double best_err = std::numeric_limits<double>::infinity(), err;
  Eigen::Isometry3d best_T = prior;
  score(prior, &best_inl, &best_err);

  std::uniform_int_distribution<int> pick(0, n - 1);
  int needed = options_.ransac_iterations;
  int it = 0;
  std::vector<int> sample(3);
  for (; it < std::min(needed, options_.ransac_iterations); ++it) {
    sample[0] = pick(rng);
    do sample[1] = pick(rng); while (sample[1] == sample[0]);
    do sample[2] = pick(rng); while (sample[2] == sample[0] || sample[2] == sample[1]);
    Eigen::Isometry3d T = prior;
    refine_motion(cam, c, sample, 10, &T);
    score(T, &inl, &err);
    if (inl.size() > best_inl.size() || (inl.size() == best_inl.size() && err < best_err)) {
      best_inl.swap(inl);
      best_err = err;
      best_T = T;
      const double w = double(best_inl.size()) / n;
      const double denom = std::log(std::max(1e-12, 1.0 - w * w * w));
      if (denom < 0) needed = int(std::ceil(std::log(1.0 - options_.ransac_confidence) / denom));
    }
  }
  out.ransac_iterations = it;
  if (int(best_inl.size()) < options_.min_correspondences) return out;

  // Refine on the inliers, re-select inliers with the refined motion, refine again.
  Eigen::Isometry3d T = best_T;
  Matrix6d H;
  for (int pass = 0; pass < 2; ++pass) {
    refine_motion(cam, c, best_inl, options_.gauss_newton_iterations, &T, &H);
    score(T, &inl, &err);
    if (int(inl.size()) < options_.min_correspondences) break;
    best_inl = inl;
  }
  const double ssr = refine_motion(cam, c, best_inl, options_.gauss_newton_iterations, &T, &H);
  const int m = 4 * int(best_inl.size());
  const double sigma2 = std::max(options_.min_pixel_sigma * options_.min_pixel_sigma, ssr / std::max(1, m - 6));
  Eigen::FullPivLU<Matrix6d> lu(H);
  if (!lu.isInvertible() || !T.matrix().allFinite()) return out;
  out.covariance = sigma2 * lu.inverse();
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose()).eval();
  out.T_cur_prev = T;
  out.num_inliers = int(best_inl.size());
  for (int i : best_inl) out.inliers[i] = true;
  out.rms_px = std::sqrt(ssr / std::max(1, m));
  out.success = true;
  return out;
}

}  // namespace kestrel::stereo_odometry
