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

#include <optional>
#include <vector>

#include "kestrel/graph_slam/pose_graph.h"

namespace kestrel::graph_slam {

struct ConsistencyGateOptions {
  bool enabled = true;
  /// Threshold on e^T (S_path + S_loop)^-1 e, e = 6-vector difference of the PnP loop and the
  /// graph prediction (dimensionless). 16.81 = chi2 quantile 0.99 for 6 dof, the same level as
  /// the back end's loop gate.
  double chi2_threshold = 16.81;
};

/// Covariance of a relative pose predicted by the graph.
struct PathCovariance {
  Matrix6d covariance = Matrix6d::Zero();  ///< right perturbation, see the file comment
  int edges = 0;                           ///< edges on the path
  int loop_edges = 0;                      ///< of which loop edges
};

/// Result of testing one loop transform against the graph.
struct ConsistencyCheck {
  bool applicable = false;  ///< false: the nodes are not connected in the graph (nothing to test)
  bool consistent = true;
  double chi2 = 0;          ///< Mahalanobis distance squared
  Vector6d error = Vector6d::Zero();  ///< measured minus predicted (x, y, z [m], rotation vector [rad])
  PathCovariance path;
};

/// Adjoint of T over (translation, rotation) under the right-perturbation convention:
/// T [R(phi), rho] T^-1 = [R(Ad_rot), Ad_trans] to first order, with (rho', phi') = Ad(T) (rho, phi).
Matrix6d adjoint(const Eigen::Isometry3d& T);

/// Covariance over (x, y, z, rotX, rotY, rotZ) from an edge information over (x, y, z, qx, qy, qz)
/// (the inverse of information_from_covariance). Throws std::invalid_argument if singular.
Matrix6d covariance_from_information(const Matrix6d& information);

/// Relative-pose uncertainty between graph nodes along active edges. The path is the one of least
/// summed translational variance (Dijkstra; trace of each edge's translation covariance), then
/// the full 6x6 covariance is compounded along it to first order. That is not the marginal of
/// the whole graph (parallel paths would only shrink it), so the gate errs on the wide side.
/// Edge covariances are cached by edge index (edges are only ever appended).
class RelativePoseUncertainty {
 public:
  /// Covariance of T_from_to; nullopt when no active path connects the nodes.
  std::optional<PathCovariance> between(const PoseGraph& graph, int from, int to);

 private:
  std::vector<Matrix6d> edge_covariance_;
  std::vector<double> edge_weight_;
};

/// Mahalanobis test of a measured T_from_to (covariance `measurement_covariance`, same
/// convention) against the graph's current poses T_map_from^-1 T_map_to.
ConsistencyCheck check_loop_consistency(const PoseGraph& graph, int from, int to, const Eigen::Isometry3d& T_from_to,
                                        const Matrix6d& measurement_covariance, const ConsistencyGateOptions& options,
                                        RelativePoseUncertainty& uncertainty);

}  // namespace kestrel::graph_slam
