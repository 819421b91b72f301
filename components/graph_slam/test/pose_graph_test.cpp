#include <gtest/gtest.h>

#include <ceres/ceres.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <random>

#include "kestrel/common/error.h"
#include "kestrel/graph_slam/pose_graph.h"

using namespace kestrel;
using namespace kestrel::graph_slam;

namespace {

Eigen::Isometry3d pose(double x, double y, double z, double yaw, double pitch = 0, double roll = 0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

Eigen::Isometry3d perturb(std::mt19937& rng, double st, double sr) {
  std::normal_distribution<double> g(0, 1);
  return pose(st * g(rng), st * g(rng), st * g(rng), sr * g(rng), sr * g(rng), sr * g(rng));
}

// Square loop of `n` poses; odometry with noise; a loop edge between the last and the first.
struct LoopWorld {
  std::vector<Eigen::Isometry3d> truth;
  PoseGraph graph;
};

LoopWorld noisy_loop(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  LoopWorld w;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    w.truth.push_back(pose(10 * std::cos(a), 10 * std::sin(a), 0.5 * std::sin(3 * a), a + M_PI / 2));
  }
  Eigen::Isometry3d odom = w.truth[0];
  w.graph.add_node(odom);
  Matrix6d cov = Matrix6d::Zero();
  cov.diagonal() << 0.01, 0.01, 0.01, 1e-4, 1e-4, 1e-4;
  for (int i = 1; i < n; ++i) {
    const Eigen::Isometry3d meas = w.truth[i - 1].inverse() * w.truth[i] * perturb(rng, 0.1, 0.01);
    odom = odom * meas;
    w.graph.add_node(odom);
    PoseGraphEdge e;
    e.from = i - 1;
    e.to = i;
    e.T_from_to = meas;
    e.information = information_from_covariance(cov);
    w.graph.add_edge(e);
  }
  PoseGraphEdge loop;
  loop.from = 0;
  loop.to = n - 1;
  loop.T_from_to = w.truth[0].inverse() * w.truth[n - 1];
  loop.information = information_from_covariance(cov * 0.01);
  loop.type = EdgeType::kLoop;
  w.graph.add_edge(loop);
  return w;
}

double rmse(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (a[i].translation() - b[i].translation()).squaredNorm();
  return std::sqrt(s / a.size());
}

}  // namespace

TEST(PoseGraph, ResidualZeroAtTruthAndMatchesG2oChi2) {
  const Eigen::Isometry3d a = pose(1, 2, 3, 0.3, 0.1, -0.2), b = pose(-1, 0.5, 2, -0.7, 0.2, 0.1);
  EXPECT_LT(edge_error(a, b, a.inverse() * b).norm(), 1e-12);
  // Small rotation about z by theta: e_q = sin(theta/2) on qz.
  const Eigen::Isometry3d c = b * pose(0, 0, 0, 0.02);
  const Vector6d e = edge_error(a, c, a.inverse() * b);
  EXPECT_NEAR(e(5), std::sin(0.01), 1e-12);
  EXPECT_NEAR(e.head<5>().norm(), 0, 1e-12);
}

TEST(PoseGraph, InformationFromCovarianceScalesRotationBlock) {
  Matrix6d cov = Matrix6d::Identity() * 0.04;
  const Matrix6d info = information_from_covariance(cov);
  EXPECT_NEAR(info(0, 0), 25.0, 1e-9);
  EXPECT_NEAR(info(3, 3), 100.0, 1e-9);  // 4 / 0.04
  cov(0, 0) = -1;
  EXPECT_THROW(information_from_covariance(cov), std::invalid_argument);
}

TEST(PoseGraph, OptimisedLoopBeatsOdometry) {
  LoopWorld w = noisy_loop(60, 11);
  const double before = rmse(w.graph.poses(), w.truth);
  const double chi2_before = w.graph.chi2();
  const OptimizationSummary s = w.graph.optimize();
  const double after = rmse(w.graph.poses(), w.truth);
  EXPECT_LT(s.final_chi2, chi2_before);
  EXPECT_LT(after, 0.5 * before) << "before " << before << " after " << after;
  EXPECT_TRUE(w.graph.pose(0).isApprox(w.truth[0], 1e-12));  // first node fixed
}

TEST(PoseGraph, FalseLoopEdgeMovesNoPoseMuch) {
  LoopWorld w = noisy_loop(60, 12);
  PoseGraph clean = w.graph;
  clean.optimize();
  PoseGraphEdge wrong;
  wrong.from = 10;
  wrong.to = 40;  // ~19 m apart: claims they are at the same place
  wrong.T_from_to = Eigen::Isometry3d::Identity();
  Matrix6d cov = Matrix6d::Zero();
  cov.diagonal() << 1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6;
  wrong.information = information_from_covariance(cov);
  wrong.type = EdgeType::kLoop;
  w.graph.add_edge(wrong);
  const OptimizationSummary s = w.graph.optimize();
  double worst = 0;
  for (size_t i = 0; i < clean.num_nodes(); ++i)
    worst = std::max(worst, (clean.pose(i).translation() - w.graph.pose(i).translation()).norm());
  EXPECT_LT(worst, 0.3);
  EXPECT_EQ(s.loops_switched_off, 1);
  EXPECT_FALSE(w.graph.edges().back().active);
  // Without any robustness the same edge bends the map by metres: the test can fail.
  PoseGraph naive = w.graph;
  naive.mutable_edges().back().active = true;
  OptimizerOptions plain;
  plain.loop_loss_scale = 0;
  plain.loop_chi2_gate = 0;
  naive.optimize(plain);
  double naive_worst = 0;
  for (size_t i = 0; i < clean.num_nodes(); ++i)
    naive_worst = std::max(naive_worst, (clean.pose(i).translation() - naive.pose(i).translation()).norm());
  EXPECT_GT(naive_worst, 1.0);
}

TEST(PoseGraph, AutodiffJacobianMatchesNumericDifferences) {
  LoopWorld w = noisy_loop(8, 13);
  const PoseGraphEdge& e = w.graph.edges()[2];
  std::unique_ptr<ceres::CostFunction> cost(make_edge_cost(e));
  const Eigen::Isometry3d Ti = w.graph.pose(e.from) * pose(0.3, -0.2, 0.1, 0.2, 0.1, -0.1);
  const Eigen::Isometry3d Tj = w.graph.pose(e.to);
  double pi[3], qi[4], pj[3], qj[4];
  Eigen::Map<Eigen::Vector3d>{pi} = Ti.translation();
  Eigen::Map<Eigen::Quaterniond>{qi} = Eigen::Quaterniond(Ti.linear());
  Eigen::Map<Eigen::Vector3d>{pj} = Tj.translation();
  Eigen::Map<Eigen::Quaterniond>{qj} = Eigen::Quaterniond(Tj.linear());
  ceres::EigenQuaternionManifold qm;
  std::vector<const ceres::Manifold*> manifolds = {nullptr, &qm, nullptr, &qm};
  ceres::NumericDiffOptions nd;
  ceres::GradientChecker checker(cost.get(), &manifolds, nd);
  ceres::GradientChecker::ProbeResults results;
  const double* params[] = {pi, qi, pj, qj};
  EXPECT_TRUE(checker.Probe(params, 1e-6, &results)) << results.error_log;
  // Residual at the perturbed pose equals L^T e of the closed-form error.
  Eigen::Matrix<double, 6, 1> r;
  cost->Evaluate(params, r.data(), nullptr);
  const Vector6d err = edge_error(Ti, Tj, e.T_from_to);
  EXPECT_NEAR(r.squaredNorm(), err.dot(e.information * err), 1e-9 * (1 + r.squaredNorm()));
}

TEST(PoseGraph, G2oRoundTrip) {
  LoopWorld w = noisy_loop(20, 14);
  const auto path = (std::filesystem::temp_directory_path() / "kestrel_pg_roundtrip.g2o").string();
  write_g2o(path, w.graph);
  const PoseGraph back = read_g2o(path);
  ASSERT_EQ(back.num_nodes(), w.graph.num_nodes());
  ASSERT_EQ(back.num_edges(), w.graph.num_edges());
  for (size_t i = 0; i < back.num_nodes(); ++i) EXPECT_TRUE(back.pose(i).isApprox(w.graph.pose(i), 1e-12));
  EXPECT_NEAR(back.chi2(), w.graph.chi2(), 1e-9 * (1 + w.graph.chi2()));
  std::ofstream(path) << "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nEDGE_SE3:QUAT 0 7 0 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 "
                         "1 0 0 1 0 1\n";
  try {
    read_g2o(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2);
  }
  std::ofstream(path) << "VERTEX_SE3:QUAT 0 0 0 0 0 0 0\n";
  EXPECT_THROW(read_g2o(path), InputError);
  std::filesystem::remove(path);
}

TEST(PoseGraph, ParkingGarageReducesChi2) {
  const std::string path = "../shared/data/g2o/parking-garage.g2o";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "parking-garage.g2o absent";
  std::vector<int> ids;
  PoseGraph g = read_g2o(path, &ids);
  EXPECT_EQ(g.num_nodes(), 1661u);
  EXPECT_EQ(g.num_edges(), 6275u);
  OptimizerOptions o;
  o.loop_loss_scale = 0;
  o.loop_chi2_gate = 0;
  const auto s = g.optimize(o);
  EXPECT_LT(s.final_chi2, 0.1 * s.initial_chi2);
  EXPECT_TRUE(s.converged);
}
