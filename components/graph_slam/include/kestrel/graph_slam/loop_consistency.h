// Consistency gate for geometrically verified loop closures: before a PnP loop transform enters
// the pose graph it is compared with the graph's current estimate of the same relative pose.
//
// Why: PnP only proves that the two images show one rigid scene, not that it is the same place.
// Periodic textures (a wall tile repeated every few metres, look-alike trees) give a consistent
// but shifted PnP solution metres away from the truth. The graph already knows roughly where the
// two nodes are relative to each other; how well it knows that is the covariance compounded
// along the graph path between them (odometry since the last loop, or loop edges). The gate is
// a Mahalanobis test of the PnP transform against that prediction, so it widens with the drift
// the odometry may have accumulated and needs no per-world distance constant.
//
// Perturbation convention (all covariances here): over (x, y, z, rotX, rotY, rotZ) [m, rad] on
// the right, T = T_hat * [R(phi), rho], i.e. in the frame of the pose's child (for T_a_b: in b),
// the same convention as the odometry keyframe covariance and the PnP loop covariance.
#pragma once

#include <cmath>
#include <optional>
#include <vector>

#include "kestrel/graph_slam/pose_graph.h"

namespace kestrel::graph_slam {

struct ConsistencyGateOptions {
  bool enabled = true;
  /// Threshold on e^T (S_path + S_drift + S_loop)^-1 e, e = 6-vector difference of the PnP loop
  /// and the graph prediction (dimensionless). 16.81 = chi2 quantile 0.99 for 6 dof, the same
  /// level as the back end's loop gate.
  double chi2_threshold = 16.81;
  /// Systematic odometry drift that the VO's normal-matrix covariance does not model (it treats
  /// frames as independent; scale and calibration errors are correlated over the whole flight,
  /// so they grow linearly with distance, not with its square root). 1-sigma, isotropic, per
  /// metre of odometry on the prediction path. Defaults: an upper bound of the stereo VO's
  /// measured relative drift on the shipped worlds (docs/odometry.md: 0.29-0.53 %, 0.020-0.050
  /// deg/m); a property of the VO, not of a world. Measured without it on loop_course: correct
  /// revisits 0.6 m / 1.3 deg off after 180 m had chi2 30-40 (VO covariance alone: 0.19 m).
  double drift_translation_per_m = 0.005;      ///< m per m
  /// Rotation drift only widens the rotation part of the gate (added in the end frame, no lever
  /// arm into translation; see check_loop_consistency), so it may be loose: measured on loop_course,
  /// 1.3 deg after 180 m = 0.007 deg/m.
  double drift_rotation_per_m = 0.05 * M_PI / 180.0;  ///< rad per m
};

/// A relative pose predicted by the graph: the edge measurements composed along one path, and
/// the covariance compounded along the same path (so the two are consistent whether or not the
/// graph has been optimised since its last edges were added).
struct PathCovariance {
  Eigen::Isometry3d T_from_to = Eigen::Isometry3d::Identity();  ///< composed edge measurements
  Matrix6d covariance = Matrix6d::Zero();  ///< right perturbation, see the file comment
  int edges = 0;                           ///< edges on the path
  int loop_edges = 0;                      ///< of which loop edges
  double odometry_length_m = 0;            ///< summed translation of the odometry edges on the path
};

/// Result of testing one loop transform against the graph.
struct ConsistencyCheck {
  bool applicable = false;  ///< false: the nodes are not connected in the graph (nothing to test)
  bool consistent = true;
  double chi2 = 0;          ///< Mahalanobis distance squared
  Vector6d error = Vector6d::Zero();  ///< measured minus predicted (x, y, z [m], rotation vector [rad])
  PathCovariance path;  ///< covariance including the drift terms
};

/// Right-perturbation difference of two poses: the 6-vector (translation [m], rotation vector
/// [rad]) of A^-1 B, i.e. B = A * [R(phi), rho] (the convention of the file comment).
Vector6d box_minus(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B);

/// Adjoint of T over (translation, rotation) under the right-perturbation convention:
/// T [R(phi), rho] T^-1 = [R(Ad_rot), Ad_trans] to first order, with (rho', phi') = Ad(T) (rho, phi).
Matrix6d adjoint(const Eigen::Isometry3d& T);

/// Covariance over (x, y, z, rotX, rotY, rotZ) from an edge information over (x, y, z, qx, qy, qz)
/// (the inverse of information_from_covariance). Throws std::invalid_argument if singular.
Matrix6d covariance_from_information(const Matrix6d& information);

/// Relative-pose uncertainty between graph nodes along active edges. The path is the one of least
/// summed translational 1-sigma (Dijkstra; per edge sqrt(trace of its translation covariance) +
/// drift_per_m * its length for odometry edges), then the full 6x6 covariance is compounded
/// along it to first order. That is not the marginal of the whole graph (parallel paths would
/// only shrink it), so the gate errs on the wide side. Edge covariances are cached by edge index
/// (edges are only ever appended).
class RelativePoseUncertainty {
 public:
  /// Covariance of T_from_to (drift not included, see odometry_length_m); nullopt when no active
  /// path connects the nodes.
  std::optional<PathCovariance> between(const PoseGraph& graph, int from, int to, double drift_per_m = 0.0);

 private:
  std::vector<Matrix6d> edge_covariance_;
  std::vector<double> edge_sigma_;  // sqrt(trace) of each edge's translation covariance, m
};

/// Mahalanobis test of a measured T_from_to (covariance `measurement_covariance`, same
/// convention) against the path prediction of RelativePoseUncertainty::between. Why the path and
/// not the optimised poses T_map_from^-1 T_map_to: the poses are only consistent with the loop
/// edges after an optimisation (optimize_on_loop may be off), the path composition always is.
/// The path covariance is widened by the drift terms of `options` times its odometry length.
ConsistencyCheck check_loop_consistency(const PoseGraph& graph, int from, int to, const Eigen::Isometry3d& T_from_to,
                                        const Matrix6d& measurement_covariance, const ConsistencyGateOptions& options,
                                        RelativePoseUncertainty& uncertainty);

}  // namespace kestrel::graph_slam
