#include "kestrel/graph_slam/loop_consistency.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <queue>
#include <stdexcept>

namespace kestrel::graph_slam {
namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// One traversal step: the relative pose from the current node to the next and its covariance.
struct Step {
  int next = -1;
  int edge = -1;
  bool forward = true;  // edge.from == current node
};

}  // namespace

Vector6d box_minus(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  const Eigen::Isometry3d D = A.inverse() * B;
  const Eigen::AngleAxisd aa(D.linear());
  Vector6d v;
  v << D.translation(), aa.angle() * aa.axis();
  return v;
}

Matrix6d adjoint(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d R = T.linear();
  Matrix6d A = Matrix6d::Zero();
  A.topLeftCorner<3, 3>() = R;
  A.topRightCorner<3, 3>() = skew(T.translation()) * R;
  A.bottomRightCorner<3, 3>() = R;
  return A;
}

Matrix6d covariance_from_information(const Matrix6d& information) {
  Eigen::FullPivLU<Matrix6d> lu(information);
  if (!information.allFinite() || !lu.isInvertible())
    throw std::invalid_argument("edge information is not invertible");
  // Inverse of information_from_covariance: e_q = J e_angle, J = diag(1,1,1,1/2,1/2,1/2).
  Vector6d j_inv;
  j_inv << 1, 1, 1, 2, 2, 2;
  const Matrix6d cov = j_inv.asDiagonal() * lu.inverse() * j_inv.asDiagonal();
  return 0.5 * (cov + cov.transpose());
}

std::optional<PathCovariance> RelativePoseUncertainty::between(const PoseGraph& graph, int from, int to,
                                                               double drift_per_m) {
  const auto& edges = graph.edges();
  const int n = static_cast<int>(graph.num_nodes());
  if (from < 0 || to < 0 || from >= n || to >= n) throw std::invalid_argument("node index out of range");
  for (size_t i = edge_covariance_.size(); i < edges.size(); ++i) {
    edge_covariance_.push_back(covariance_from_information(edges[i].information));
    edge_sigma_.push_back(std::sqrt(edge_covariance_.back().topLeftCorner<3, 3>().trace()));
  }
  auto odometry_length = [&](int i) {
    return edges[i].type == EdgeType::kOdometry ? edges[i].T_from_to.translation().norm() : 0.0;
  };
  if (from == to) return PathCovariance{};

  std::vector<std::vector<Step>> adjacency(n);
  for (size_t i = 0; i < edges.size(); ++i) {
    if (!edges[i].active) continue;
    adjacency[edges[i].from].push_back({edges[i].to, static_cast<int>(i), true});
    adjacency[edges[i].to].push_back({edges[i].from, static_cast<int>(i), false});
  }
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> dist(n, inf);
  std::vector<Step> via(n);  // via[v] = step that reached v (next = predecessor)
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  dist[from] = 0;
  queue.push({0, from});
  while (!queue.empty()) {
    const auto [d, u] = queue.top();
    queue.pop();
    if (d > dist[u]) continue;
    if (u == to) break;
    for (const Step& s : adjacency[u]) {
      const double nd = d + edge_sigma_[s.edge] + drift_per_m * odometry_length(s.edge);
      if (nd < dist[s.next]) {
        dist[s.next] = nd;
        via[s.next] = {u, s.edge, s.forward};
        queue.push({nd, s.next});
      }
    }
  }
  if (dist[to] == inf) return std::nullopt;

  std::vector<Step> path;  // from `to` back to `from`
  for (int v = to; v != from; v = via[v].next) path.push_back(via[v]);
  PathCovariance out;
  // Compounding T_a_c = T_a_b T_b_c under right perturbations:
  //   S_ac = Ad(T_b_c^-1) S_ab Ad(T_b_c^-1)^T + S_bc.
  // A backwards edge contributes T = T_e^-1 with covariance Ad(T_e) S_e Ad(T_e)^T.
  for (auto it = path.rbegin(); it != path.rend(); ++it) {
    const PoseGraphEdge& e = edges[it->edge];
    const Eigen::Isometry3d T_step = it->forward ? e.T_from_to : e.T_from_to.inverse();
    Matrix6d S_step = edge_covariance_[it->edge];
    if (!it->forward) {
      const Matrix6d A = adjoint(e.T_from_to);
      S_step = A * S_step * A.transpose();
    }
    const Matrix6d A = adjoint(T_step.inverse());
    out.covariance = A * out.covariance * A.transpose() + S_step;
    out.T_from_to = out.T_from_to * T_step;
    ++out.edges;
    if (e.type == EdgeType::kLoop) ++out.loop_edges;
    out.odometry_length_m += odometry_length(it->edge);
  }
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose());
  return out;
}

ConsistencyCheck check_loop_consistency(const PoseGraph& graph, int from, int to, const Eigen::Isometry3d& T_from_to,
                                        const Matrix6d& measurement_covariance, const ConsistencyGateOptions& options,
                                        RelativePoseUncertainty& uncertainty) {
  ConsistencyCheck c;
  const auto path = uncertainty.between(graph, from, to, options.drift_translation_per_m);
  if (!path) return c;
  c.applicable = true;
  c.path = *path;
  // Isotropic, so a rotation into another frame leaves it unchanged. Added at the end of the path,
  // not compounded: the translation a correlated heading drift induces through the lever arm
  // (b * sum of edge length x distance to the end, ~5 m for 0.05 deg/m on a 180 m, 50 x 40 m loop)
  // is not modelled, only drift_translation_per_m bounds the position error.
  const double st = options.drift_translation_per_m * path->odometry_length_m;
  const double sr = options.drift_rotation_per_m * path->odometry_length_m;
  Matrix6d drift = Matrix6d::Zero();
  drift.diagonal() << st * st, st * st, st * st, sr * sr, sr * sr, sr * sr;
  c.path.covariance += drift;
  c.error = box_minus(path->T_from_to, T_from_to);
  const Matrix6d S = c.path.covariance + measurement_covariance;
  const Eigen::LDLT<Matrix6d> ldlt(S);
  if (ldlt.info() != Eigen::Success || !S.allFinite()) {
    // A degenerate covariance cannot vouch for the loop.
    c.chi2 = std::numeric_limits<double>::infinity();
  } else {
    c.chi2 = c.error.dot(ldlt.solve(c.error));
    if (!std::isfinite(c.chi2) || c.chi2 < 0) c.chi2 = std::numeric_limits<double>::infinity();
  }
  c.consistent = c.chi2 <= options.chi2_threshold;
  return c;
}

}  // namespace kestrel::graph_slam
