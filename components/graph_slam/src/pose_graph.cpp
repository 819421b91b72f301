#include "kestrel/graph_slam/pose_graph.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "kestrel/common/error.h"

namespace kestrel::graph_slam {
namespace {

// Relative-pose residual r = L^T [t_D ; sign(w_D) vec(q_D)], D = T_m^-1 (T_i^-1 T_j).
class RelativePoseResidual {
 public:
  RelativePoseResidual(const Eigen::Isometry3d& T_ij, const Matrix6d& sqrt_information_t)
      : p_m_(T_ij.translation()), q_m_inv_(Eigen::Quaterniond(T_ij.linear()).conjugate()),
        sqrt_info_t_(sqrt_information_t) {}

  template <typename T>
  bool operator()(const T* p_i_ptr, const T* q_i_ptr, const T* p_j_ptr, const T* q_j_ptr, T* out) const {
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Vec3> p_i(p_i_ptr), p_j(p_j_ptr);
    const Eigen::Map<const Eigen::Quaternion<T>> q_i(q_i_ptr), q_j(q_j_ptr);
    const Eigen::Quaternion<T> q_i_inv = q_i.conjugate();
    const Vec3 p_ij = q_i_inv * (p_j - p_i);
    const Eigen::Quaternion<T> q_m_inv = q_m_inv_.template cast<T>();
    const Eigen::Quaternion<T> q_d = q_m_inv * (q_i_inv * q_j);
    const Vec3 t_d = q_m_inv * (p_ij - p_m_.template cast<T>());
    Eigen::Matrix<T, 6, 1> e;
    e.template head<3>() = t_d;
    e.template tail<3>() = q_d.w() < T(0) ? Vec3(-q_d.vec()) : Vec3(q_d.vec());
    Eigen::Map<Eigen::Matrix<T, 6, 1>> r(out);
    r = sqrt_info_t_.template cast<T>() * e;
    return true;
  }

 private:
  Eigen::Vector3d p_m_;
  Eigen::Quaterniond q_m_inv_;
  Matrix6d sqrt_info_t_;
};

Matrix6d sqrt_information_transposed(const Matrix6d& information) {
  Eigen::LLT<Matrix6d> llt(information);
  if (llt.info() != Eigen::Success) throw std::invalid_argument("edge information is not positive definite");
  return llt.matrixL().transpose();
}

double elapsed_ms(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

Vector6d edge_error(const Eigen::Isometry3d& Ti, const Eigen::Isometry3d& Tj, const Eigen::Isometry3d& Tij) {
  const Eigen::Isometry3d D = Tij.inverse() * (Ti.inverse() * Tj);
  Eigen::Quaterniond q(D.linear());
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  Vector6d e;
  e << D.translation(), q.vec();
  return e;
}

ceres::CostFunction* make_edge_cost(const PoseGraphEdge& edge) {
  return new ceres::AutoDiffCostFunction<RelativePoseResidual, 6, 3, 4, 3, 4>(
      new RelativePoseResidual(edge.T_from_to, sqrt_information_transposed(edge.information)));
}

Matrix6d information_from_covariance(const Matrix6d& covariance) {
  if (!covariance.allFinite() || (covariance - covariance.transpose()).norm() > 1e-9 * (1 + covariance.norm()))
    throw std::invalid_argument("covariance is not a finite symmetric matrix");
  Eigen::LLT<Matrix6d> llt(covariance);
  if (llt.info() != Eigen::Success) throw std::invalid_argument("covariance is not positive definite");
  const Matrix6d info_angle = llt.solve(Matrix6d::Identity());
  // e_q = J e_angle with J = diag(1,1,1,1/2,1/2,1/2)  =>  Omega_q = J^-T Omega_angle J^-1.
  Vector6d j_inv;
  j_inv << 1, 1, 1, 2, 2, 2;
  Matrix6d info = j_inv.asDiagonal() * info_angle * j_inv.asDiagonal();
  return 0.5 * (info + info.transpose());
}

int PoseGraph::add_node(const Eigen::Isometry3d& T_map_base) {
  if (!T_map_base.matrix().allFinite()) throw std::invalid_argument("node pose is not finite");
  poses_.push_back(T_map_base);
  fixed_.push_back(poses_.size() == 1 ? 1 : 0);
  return static_cast<int>(poses_.size()) - 1;
}

void PoseGraph::add_edge(const PoseGraphEdge& edge) {
  const int n = static_cast<int>(poses_.size());
  if (edge.from < 0 || edge.from >= n || edge.to < 0 || edge.to >= n || edge.from == edge.to)
    throw std::invalid_argument("edge " + std::to_string(edge.from) + "->" + std::to_string(edge.to) +
                                " references unknown nodes");
  if (!edge.information.allFinite() || !edge.T_from_to.matrix().allFinite())
    throw std::invalid_argument("edge has non-finite values");
  if ((edge.information - edge.information.transpose()).norm() > 1e-6 * (1 + edge.information.norm()))
    throw std::invalid_argument("edge information is not symmetric");
  sqrt_information_transposed(edge.information);  // throws if not positive definite
  edges_.push_back(edge);
}

void PoseGraph::set_pose(int node, const Eigen::Isometry3d& T_map_base) { poses_.at(node) = T_map_base; }
void PoseGraph::set_fixed(int node, bool fixed) { fixed_.at(node) = fixed ? 1 : 0; }
bool PoseGraph::is_fixed(int node) const { return fixed_.at(node) != 0; }

double PoseGraph::edge_chi2(const PoseGraphEdge& edge) const {
  const Vector6d e = edge_error(poses_[edge.from], poses_[edge.to], edge.T_from_to);
  return e.dot(edge.information * e);
}

double PoseGraph::chi2() const {
  double sum = 0;
  for (const auto& e : edges_)
    if (e.active) sum += edge_chi2(e);
  return sum;
}

OptimizationSummary PoseGraph::optimize(const OptimizerOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  OptimizationSummary out;
  out.initial_chi2 = chi2();
  if (poses_.empty() || edges_.empty()) {
    out.final_chi2 = out.initial_chi2;
    out.converged = true;
    out.message = "nothing to optimise";
    return out;
  }
  for (int round = 0;; ++round) {
    std::vector<std::array<double, 3>> position(poses_.size());
    std::vector<std::array<double, 4>> rotation(poses_.size());
    for (size_t i = 0; i < poses_.size(); ++i) {
      Eigen::Map<Eigen::Vector3d>(position[i].data()) = poses_[i].translation();
      Eigen::Map<Eigen::Quaterniond>(rotation[i].data()) = Eigen::Quaterniond(poses_[i].linear()).normalized();
    }
    ceres::Problem::Options problem_options;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    ceres::EigenQuaternionManifold quaternion_manifold;
    std::vector<char> used(poses_.size(), 0);
    for (const auto& e : edges_) {
      if (!e.active) continue;
      ceres::CostFunction* cost = make_edge_cost(e);
      ceres::LossFunction* loss =
          (e.type == EdgeType::kLoop && options.loop_loss_scale > 0) ? new ceres::CauchyLoss(options.loop_loss_scale)
                                                                     : nullptr;
      problem.AddResidualBlock(cost, loss, position[e.from].data(), rotation[e.from].data(), position[e.to].data(),
                               rotation[e.to].data());
      used[e.from] = used[e.to] = 1;
    }
    bool any_fixed = false;
    for (size_t i = 0; i < poses_.size(); ++i) {
      if (!used[i]) continue;
      problem.SetManifold(rotation[i].data(), &quaternion_manifold);
      if (fixed_[i]) {
        problem.SetParameterBlockConstant(position[i].data());
        problem.SetParameterBlockConstant(rotation[i].data());
        any_fixed = true;
      }
    }
    if (!any_fixed) {  // gauge freedom: hold the first used node
      for (size_t i = 0; i < poses_.size(); ++i)
        if (used[i]) {
          problem.SetParameterBlockConstant(position[i].data());
          problem.SetParameterBlockConstant(rotation[i].data());
          break;
        }
    }
    ceres::Solver::Options solver;
    solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver.max_num_iterations = options.max_iterations;
    solver.function_tolerance = options.function_tolerance;
    solver.gradient_tolerance = options.gradient_tolerance;
    solver.parameter_tolerance = options.parameter_tolerance;
    solver.num_threads = options.num_threads;
    if (options.verbose) {
      solver.minimizer_progress_to_stdout = true;
    } else {
      solver.logging_type = ceres::SILENT;
    }
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    out.iterations += summary.num_successful_steps + summary.num_unsuccessful_steps;
    out.converged = summary.termination_type == ceres::CONVERGENCE;
    out.message = summary.message;
    if (!summary.IsSolutionUsable()) throw std::runtime_error("pose-graph optimisation failed: " + summary.message);
    for (size_t i = 0; i < poses_.size(); ++i) {
      poses_[i].translation() = Eigen::Map<const Eigen::Vector3d>(position[i].data());
      poses_[i].linear() = Eigen::Map<const Eigen::Quaterniond>(rotation[i].data()).normalized().toRotationMatrix();
    }
    // Consistency check: switch off the worst loop edge that still disagrees and re-run.
    if (options.loop_chi2_gate <= 0 || round >= 20) break;
    double worst = options.loop_chi2_gate;
    PoseGraphEdge* worst_edge = nullptr;
    for (auto& e : edges_) {
      if (!e.active || e.type != EdgeType::kLoop) continue;
      const double c = edge_chi2(e);
      if (c > worst) {
        worst = c;
        worst_edge = &e;
      }
    }
    if (!worst_edge) break;
    worst_edge->active = false;
    ++out.loops_switched_off;
  }
  out.final_chi2 = chi2();
  out.milliseconds = elapsed_ms(start);
  return out;
}

PoseGraph read_g2o(const std::string& path, std::vector<int>* ids) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open g2o file");
  PoseGraph graph;
  std::map<int, int> index_of;
  std::vector<int> file_ids;
  struct PendingEdge {
    int a, b;
    PoseGraphEdge edge;
    int line;
  };
  std::vector<PendingEdge> edges;
  std::vector<std::pair<int, int>> fixes;
  std::string line;
  int lineno = 0;
  auto read_pose = [&](std::istringstream& ss, const char* what) {
    double v[7];
    for (double& x : v)
      if (!(ss >> x) || !std::isfinite(x)) throw InputError(path, what, "expected 7 finite pose values", lineno);
    Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    if (q.norm() < 1e-9) throw InputError(path, what, "zero quaternion", lineno);
    q.normalize();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = q.toRotationMatrix();
    T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    return T;
  };
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ss(line);
    std::string tag;
    if (!(ss >> tag) || tag[0] == '#') continue;
    if (tag == "VERTEX_SE3:QUAT") {
      int id;
      if (!(ss >> id)) throw InputError(path, tag, "missing vertex id", lineno);
      const Eigen::Isometry3d T = read_pose(ss, "VERTEX_SE3:QUAT");
      if (index_of.count(id)) throw InputError(path, tag, "duplicate vertex id " + std::to_string(id), lineno);
      index_of[id] = graph.add_node(T);
      file_ids.push_back(id);
    } else if (tag == "EDGE_SE3:QUAT") {
      PendingEdge p;
      p.line = lineno;
      if (!(ss >> p.a >> p.b)) throw InputError(path, tag, "missing vertex ids", lineno);
      p.edge.T_from_to = read_pose(ss, "EDGE_SE3:QUAT");
      for (int r = 0; r < 6; ++r)
        for (int c = r; c < 6; ++c) {
          double x;
          if (!(ss >> x) || !std::isfinite(x))
            throw InputError(path, tag, "expected 21 finite information entries", lineno);
          p.edge.information(r, c) = p.edge.information(c, r) = x;
        }
      // Edges between non-consecutive vertices are treated as loop closures (robust loss).
      p.edge.type = std::abs(p.b - p.a) == 1 ? EdgeType::kOdometry : EdgeType::kLoop;
      edges.push_back(p);
    } else if (tag == "FIX") {
      int id;
      while (ss >> id) fixes.emplace_back(id, lineno);
    } else {
      throw InputError(path, tag, "unsupported g2o element (only VERTEX_SE3:QUAT, EDGE_SE3:QUAT, FIX)", lineno);
    }
  }
  for (auto& p : edges) {
    auto ia = index_of.find(p.a), ib = index_of.find(p.b);
    if (ia == index_of.end() || ib == index_of.end())
      throw InputError(path, "EDGE_SE3:QUAT", "edge references an unknown vertex", p.line);
    p.edge.from = ia->second;
    p.edge.to = ib->second;
    try {
      graph.add_edge(p.edge);
    } catch (const std::invalid_argument& e) {
      throw InputError(path, "EDGE_SE3:QUAT", e.what(), p.line);
    }
  }
  if (!fixes.empty()) {
    for (size_t i = 0; i < graph.num_nodes(); ++i) graph.set_fixed(static_cast<int>(i), false);
    for (const auto& [id, l] : fixes) {
      auto it = index_of.find(id);
      if (it == index_of.end()) throw InputError(path, "FIX", "unknown vertex " + std::to_string(id), l);
      graph.set_fixed(it->second, true);
    }
  }
  if (graph.num_nodes() == 0) throw InputError(path, "", "no VERTEX_SE3:QUAT in file");
  if (ids) *ids = file_ids;
  return graph;
}

void write_g2o(const std::string& path, const PoseGraph& graph, const std::vector<int>* ids) {
  std::ofstream out(path);
  if (!out) throw InputError(path, "", "cannot write g2o file");
  out << std::setprecision(17);
  auto id_of = [&](int i) { return ids ? ids->at(i) : i; };
  auto pose = [&](const Eigen::Isometry3d& T) {
    const Eigen::Quaterniond q(T.linear());
    out << T.translation().x() << ' ' << T.translation().y() << ' ' << T.translation().z() << ' ' << q.x() << ' '
        << q.y() << ' ' << q.z() << ' ' << q.w();
  };
  for (size_t i = 0; i < graph.num_nodes(); ++i) {
    out << "VERTEX_SE3:QUAT " << id_of(static_cast<int>(i)) << ' ';
    pose(graph.pose(static_cast<int>(i)));
    out << '\n';
  }
  for (const auto& e : graph.edges()) {
    if (!e.active) continue;
    out << "EDGE_SE3:QUAT " << id_of(e.from) << ' ' << id_of(e.to) << ' ';
    pose(e.T_from_to);
    for (int r = 0; r < 6; ++r)
      for (int c = r; c < 6; ++c) out << ' ' << e.information(r, c);
    out << '\n';
  }
  for (size_t i = 0; i < graph.num_nodes(); ++i)
    if (graph.is_fixed(static_cast<int>(i))) out << "FIX " << id_of(static_cast<int>(i)) << '\n';
  if (!out) throw InputError(path, "", "write failed");
}

}  // namespace kestrel::graph_slam
