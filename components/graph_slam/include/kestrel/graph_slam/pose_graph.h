// SE(3) pose graph and its Ceres 2.1 optimiser (position + EigenQuaternionManifold per node).
//
// Frames: node poses are T_map_base (pose of the body in the map frame), metres. An edge
// i -> j holds the measured relative pose T_i_j (pose of node j in node i's frame).
//
// Residual (the g2o EDGE_SE3:QUAT convention, so chi2 values compare with g2o):
//   D = T_ij_measured^-1 * (T_i^-1 T_j),  e = [D.translation ; D.quaternion.vec (w >= 0)]  (6)
// weighted by the square-root information: r = L^T e with L L^T = Omega. The information
// matrix is over (x, y, z, qx, qy, qz); information_from_covariance() converts a covariance
// over (x, y, z, rotX, rotY, rotZ) [m, rad] (REP-103 order) into it (q.vec ~= angle / 2).
// chi2 = sum e^T Omega e over active edges (robust loss not applied), as g2o prints it.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

namespace ceres {
class CostFunction;
}

namespace kestrel::graph_slam {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

enum class EdgeType : uint8_t { kOdometry = 0, kLoop = 1 };

struct PoseGraphEdge {
  int from = 0;  ///< node index
  int to = 0;    ///< node index
  Eigen::Isometry3d T_from_to = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();  ///< over (x, y, z, qx, qy, qz)
  EdgeType type = EdgeType::kOdometry;
  bool active = true;  ///< inactive edges (rejected by the consistency check) are ignored
};

struct OptimizerOptions {
  int max_iterations = 100;
  double function_tolerance = 1e-6;
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-8;
  /// Cauchy loss on loop edges with this scale in whitened units (sqrt of chi2); <= 0 disables.
  /// Not 1: drifted odometry gives a correct loop a large initial residual, and a tight kernel
  /// would freeze it out (local minimum); a wrong loop (hundreds of sigmas) is still ignored.
  double loop_loss_scale = 5.0;
  /// After optimising, loop edges whose chi2 stays above this are switched off and the graph is
  /// re-optimised (a wrong loop cannot bend the map). <= 0 disables. 16.81 = chi2(6 dof, 99%).
  double loop_chi2_gate = 16.81;
  int num_threads = 1;
  bool verbose = false;
};

struct OptimizationSummary {
  double initial_chi2 = 0;
  double final_chi2 = 0;
  int iterations = 0;
  double milliseconds = 0;
  bool converged = false;
  int loops_switched_off = 0;
  std::string message;
};

class PoseGraph {
 public:
  /// Returns the new node's index.
  int add_node(const Eigen::Isometry3d& T_map_base);
  /// Throws std::invalid_argument for unknown node indices or a non-symmetric/non-finite information.
  void add_edge(const PoseGraphEdge& edge);
  void set_pose(int node, const Eigen::Isometry3d& T_map_base);
  /// Nodes held constant during optimisation (default: node 0 once it exists).
  void set_fixed(int node, bool fixed);
  bool is_fixed(int node) const;

  size_t num_nodes() const { return poses_.size(); }
  size_t num_edges() const { return edges_.size(); }
  const Eigen::Isometry3d& pose(int node) const { return poses_.at(node); }
  const std::vector<Eigen::Isometry3d>& poses() const { return poses_; }
  const std::vector<PoseGraphEdge>& edges() const { return edges_; }
  std::vector<PoseGraphEdge>& mutable_edges() { return edges_; }

  /// Sum of e^T Omega e over active edges at the current poses.
  double chi2() const;
  /// chi2 of one edge at the current poses.
  double edge_chi2(const PoseGraphEdge& edge) const;

  /// Levenberg-Marquardt with a sparse Cholesky solver; the poses are updated in place.
  OptimizationSummary optimize(const OptimizerOptions& options = {});

 private:
  std::vector<Eigen::Isometry3d> poses_;
  std::vector<uint8_t> fixed_;
  std::vector<PoseGraphEdge> edges_;
};

/// 6-vector error of an edge (see the file comment) for poses Ti, Tj.
Vector6d edge_error(const Eigen::Isometry3d& Ti, const Eigen::Isometry3d& Tj, const Eigen::Isometry3d& Tij);

/// The autodiff residual of one edge (parameter blocks p_i[3], q_i[4] (x,y,z,w), p_j[3], q_j[4]);
/// caller owns it. Exposed for gradient checks.
ceres::CostFunction* make_edge_cost(const PoseGraphEdge& edge);

/// Information over (x, y, z, qx, qy, qz) from a covariance over (x, y, z, rotX, rotY, rotZ).
/// Throws std::invalid_argument if the covariance is not symmetric positive definite.
Matrix6d information_from_covariance(const Matrix6d& covariance);

/// g2o text format: VERTEX_SE3:QUAT id x y z qx qy qz qw, EDGE_SE3:QUAT i j x y z qx qy qz qw
/// + 21 upper-triangular information entries, FIX id. Other tags are InputErrors naming line.
/// The vertex ids of the file are returned in `ids` (graph index -> file id).
PoseGraph read_g2o(const std::string& path, std::vector<int>* ids = nullptr);
void write_g2o(const std::string& path, const PoseGraph& graph, const std::vector<int>* ids = nullptr);

}  // namespace kestrel::graph_slam
