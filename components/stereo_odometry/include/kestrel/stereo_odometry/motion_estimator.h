// Frame-to-frame stereo motion estimation (libviso2-style, thesis eq. 4.27/4.28).
//
// Input: 3D points X_i triangulated in the PREVIOUS rectified left camera optical frame
// (z forward, x right, y down; metres) and their observations in the CURRENT left and right
// rectified images (pixels). Output: T_cur_prev, the rigid transform mapping previous-camera
// coordinates into current-camera coordinates (X_cur = R X_prev + t), minimising
//   sum_i |x_i^l - pi^l(T X_i)|^2 + |x_i^r - pi^r(T X_i)|^2          (eq. 4.28)
// with pi^l(X) = (fx X/Z + cx, fy Y/Z + cy), pi^r(X) = pi^l(X - (b, 0, 0)).
// RANSAC over 3-point minimal sets (each solved by Gauss-Newton from the motion prior), then
// Levenberg-Marquardt refinement on all inliers, inlier re-selection, refinement again.
//
// Perturbation convention (Jacobians, covariance): T <- Exp(delta) * T with
// delta = (rho_x, rho_y, rho_z, phi_x, phi_y, phi_z) - translation first, then rotation
// vector, both in the current camera frame; the first-order update is
// X' = X + phi x X + rho. This is REP-103's (x, y, z, rotX, rotY, rotZ) order.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <vector>

namespace kestrel::stereo_odometry {

/// Rectified stereo pinhole model (pixels, metres).
struct StereoCamera {
  double fx = 500, fy = 500, cx = 319.5, cy = 239.5;
  double baseline = 0.12;  ///< right camera at +x of the left camera, metres
};

/// One temporal correspondence.
struct StereoCorrespondence {
  Eigen::Vector3d X_prev;     ///< metres, previous left camera optical frame
  Eigen::Vector2d left_cur;   ///< pixels, current left image
  Eigen::Vector2d right_cur;  ///< pixels, current right image
};

struct MotionEstimatorOptions {
  int ransac_iterations = 200;      ///< upper bound; stops early when confidence is reached
  double ransac_confidence = 0.999;
  double inlier_threshold_px = 2.0; ///< per image, Euclidean reprojection error
  int gauss_newton_iterations = 20;
  int min_correspondences = 6;      ///< below this the estimate fails
  double min_pixel_sigma = 0.3;     ///< floor of the residual sigma used for the covariance, px
  uint32_t seed = 42;
};

struct MotionEstimate {
  bool success = false;
  Eigen::Isometry3d T_cur_prev = Eigen::Isometry3d::Identity();
  /// Covariance of delta (see top of file) = sigma^2 (J^T J)^-1 from the Gauss-Newton normal
  /// matrix at the solution; sigma^2 from the inlier residuals (floored).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity();
  std::vector<bool> inliers;  ///< one per correspondence
  int num_inliers = 0;
  double rms_px = 0;          ///< inlier RMS reprojection error (all 4 coordinates)
  int ransac_iterations = 0;
};

/// Predicted observation (uL, vL, uR, vR) of X under T and, optionally, its Jacobian with
/// respect to delta. Returns false when the point is behind either camera (Z <= 1e-6).
bool project_stereo(const StereoCamera& cam, const Eigen::Isometry3d& T, const Eigen::Vector3d& X,
                    Eigen::Vector4d* uv, Eigen::Matrix<double, 4, 6>* J = nullptr);

/// T <- Exp(delta) T (exact SE(3) exponential of the rotation part, translation added after).
Eigen::Isometry3d apply_delta(const Eigen::Matrix<double, 6, 1>& delta, const Eigen::Isometry3d& T);

/// Gauss-Newton/LM on the given correspondences (all treated as inliers) from `T`.
/// Returns the final sum of squared residuals; `normal` (optional) receives J^T J.
double refine_motion(const StereoCamera& cam, const std::vector<StereoCorrespondence>& c,
                     const std::vector<int>& use, int iterations, Eigen::Isometry3d* T,
                     Eigen::Matrix<double, 6, 6>* normal = nullptr);

class MotionEstimator {
 public:
  explicit MotionEstimator(MotionEstimatorOptions options = {});
  /// `prior` is the predicted T_cur_prev (motion model); it seeds every minimal-set solve
  /// and is itself tested as a hypothesis.
  MotionEstimate estimate(const StereoCamera& cam, const std::vector<StereoCorrespondence>& c,
                          const Eigen::Isometry3d& prior = Eigen::Isometry3d::Identity());
  const MotionEstimatorOptions& options() const { return options_; }

 private:
  MotionEstimatorOptions options_;
  uint32_t calls_ = 0;
};

}  // namespace kestrel::stereo_odometry
