#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/graph_slam/loop_consistency.h"
#include "kestrel/graph_slam/synthetic.h"
#include "slam_test_util.h"

using namespace kestrel;
using namespace kestrel::graph_slam;
using namespace kestrel::graph_slam::testing;

namespace {

Eigen::Isometry3d pose(double x, double y, double z, double roll, double pitch, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() << x, y, z;
  T.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return T;
}

Eigen::Isometry3d perturbation(const Vector6d& d) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = d.head<3>();
  if (d.tail<3>().norm() > 0) T.linear() = Eigen::AngleAxisd(d.tail<3>().norm(), d.tail<3>().normalized()).toRotationMatrix();
  return T;
}

Matrix6d edge_covariance() {
  Matrix6d c = Matrix6d::Zero();
  c.diagonal() << 0.02 * 0.02, 0.01 * 0.01, 0.015 * 0.015, 0.004 * 0.004, 0.003 * 0.003, 0.006 * 0.006;
  c(0, 5) = c(5, 0) = 0.3 * 0.02 * 0.006;  // some correlation, so the adjoint's off-diagonal blocks matter
  return c;
}

// A curving chain of `n` odometry edges, edge i: i -> i+1 (some backwards to exercise inversion).
PoseGraph chain(int n, const Eigen::Isometry3d& step, const std::vector<int>& reversed = {},
                const Matrix6d& covariance = edge_covariance()) {
  PoseGraph g;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  g.add_node(T);
  for (int i = 0; i < n; ++i) {
    T = T * step;
    g.add_node(T);
    PoseGraphEdge e;
    const bool rev = std::find(reversed.begin(), reversed.end(), i) != reversed.end();
    e.from = rev ? i + 1 : i;
    e.to = rev ? i : i + 1;
    e.T_from_to = rev ? step.inverse() : step;
    e.information = information_from_covariance(covariance);
    g.add_edge(e);
  }
  return g;
}

}  // namespace

TEST(LoopConsistency, CovarianceFromInformationInvertsInformationFromCovariance) {
  const Matrix6d c = edge_covariance();
  EXPECT_LT((covariance_from_information(information_from_covariance(c)) - c).norm(), 1e-12);
}

TEST(LoopConsistency, AdjointMovesARightPerturbationToTheLeft) {
  const Eigen::Isometry3d T = pose(1.0, -2.0, 0.5, 0.1, -0.2, 0.7);
  Vector6d d;
  d << 1e-5, -2e-5, 3e-5, 2e-5, 1e-5, -1e-5;
  // T exp(d) = exp(Ad(T) d) T to first order.
  const Vector6d left = box_minus(Eigen::Isometry3d::Identity(), T * perturbation(d) * T.inverse());
  EXPECT_LT((left - adjoint(T) * d).norm(), 1e-9);
}

TEST(LoopConsistency, CompoundedCovarianceMatchesMonteCarlo) {
  // 25 edges, a few traversed backwards; sample noisy edges, compose, compare sample covariance
  // of the end pose (right perturbation) with the compounded prediction.
  const int n = 25;
  const Eigen::Isometry3d step = pose(0.4, 0.05, 0.01, 0.01, 0.02, 0.08);
  const PoseGraph g = chain(n, step, {3, 11, 20});
  RelativePoseUncertainty u;
  const auto path = u.between(g, 0, n);
  ASSERT_TRUE(path);
  EXPECT_EQ(path->edges, n);
  EXPECT_EQ(path->loop_edges, 0);

  std::mt19937 rng(5);
  std::normal_distribution<double> gauss;
  const Eigen::LLT<Matrix6d> llt(edge_covariance());
  const Matrix6d L = llt.matrixL();
  Eigen::Isometry3d nominal = Eigen::Isometry3d::Identity();
  for (int i = 0; i < n; ++i) nominal = nominal * step;
  const int samples = 4000;
  Matrix6d sample_cov = Matrix6d::Zero();
  for (int s = 0; s < samples; ++s) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (const auto& e : g.edges()) {
      Vector6d z;
      for (int k = 0; k < 6; ++k) z(k) = gauss(rng);
      // Noise on the edge's own measurement, right perturbation in its child frame.
      const Eigen::Isometry3d measured = e.T_from_to * perturbation(L * z);
      T = T * (e.from < e.to ? measured : measured.inverse());
    }
    const Vector6d d = box_minus(nominal, T);
    sample_cov += d * d.transpose() / samples;
  }
  // Standard error of a variance estimate over 4000 samples ~ 2.2 %; allow 10 % per diagonal.
  for (int k = 0; k < 6; ++k)
    EXPECT_NEAR(path->covariance(k, k), sample_cov(k, k), 0.1 * sample_cov(k, k)) << "component " << k;
  // The lateral position variance is dominated by heading noise times the lever arm: far more
  // than the sum of the edges' own translation variances.
  EXPECT_GT(path->covariance(1, 1), 3.0 * n * edge_covariance()(1, 1));
}

TEST(LoopConsistency, PathPrefersATightLoopEdgeAndIgnoresInactiveOnes) {
  PoseGraph g = chain(60, pose(0.5, 0, 0, 0, 0, 0.05));
  RelativePoseUncertainty u;
  const double chain_var = u.between(g, 0, 60)->covariance.topLeftCorner<3, 3>().trace();
  PoseGraphEdge loop;
  loop.from = 0;
  loop.to = 60;
  loop.T_from_to = g.pose(0).inverse() * g.pose(60);
  Matrix6d c = Matrix6d::Identity() * 1e-4;
  loop.information = information_from_covariance(c);
  loop.type = EdgeType::kLoop;
  g.add_edge(loop);
  const auto via_loop = u.between(g, 0, 58);
  ASSERT_TRUE(via_loop);
  EXPECT_EQ(via_loop->loop_edges, 1);
  EXPECT_EQ(via_loop->edges, 3);  // 0 -> 60 -> 59 -> 58
  const double loop_var = via_loop->covariance.topLeftCorner<3, 3>().trace();
  EXPECT_LT(loop_var, 0.1 * chain_var);
  g.mutable_edges().back().active = false;
  EXPECT_EQ(u.between(g, 0, 58)->loop_edges, 0);
}

TEST(LoopConsistency, UnconnectedNodesAreNotTestable) {
  PoseGraph g = chain(3, pose(1, 0, 0, 0, 0, 0));
  g.add_node(pose(5, 5, 0, 0, 0, 0));
  RelativePoseUncertainty u;
  EXPECT_FALSE(u.between(g, 0, 4));
  const ConsistencyCheck c =
      check_loop_consistency(g, 0, 4, Eigen::Isometry3d::Identity(), edge_covariance(), {}, u);
  EXPECT_FALSE(c.applicable);
  EXPECT_TRUE(c.consistent);
}

TEST(LoopConsistency, GateAcceptsAgreementAndRejectsAShiftedPlace) {
  const PoseGraph g = chain(30, pose(0.4, 0, 0, 0, 0, 0.02));
  RelativePoseUncertainty u;
  ConsistencyGateOptions no_drift;
  no_drift.drift_translation_per_m = no_drift.drift_rotation_per_m = 0;
  const Eigen::Isometry3d predicted = g.pose(0).inverse() * g.pose(30);
  Matrix6d loop_cov = Matrix6d::Identity() * 1e-4;
  // A one-sigma disagreement (whitened by path + loop covariance): chi2 = 1, consistent.
  const auto path = u.between(g, 0, 30);
  const Matrix6d S = path->covariance + loop_cov;
  const Matrix6d L = Eigen::LLT<Matrix6d>(S).matrixL();
  Vector6d d = L * (Vector6d() << 0.6, 0, 0, 0, 0.8, 0).finished();
  const ConsistencyCheck ok = check_loop_consistency(g, 0, 30, predicted * perturbation(d), loop_cov, no_drift, u);
  EXPECT_TRUE(ok.applicable);
  EXPECT_TRUE(ok.consistent) << ok.chi2;
  EXPECT_NEAR(ok.chi2, 1.0, 0.02);
  // Four sigma (chi2 16 < 16.81) still passes, five (25) does not.
  EXPECT_TRUE(check_loop_consistency(g, 0, 30, predicted * perturbation(4.0 * d), loop_cov, no_drift, u).consistent);
  EXPECT_FALSE(check_loop_consistency(g, 0, 30, predicted * perturbation(5.0 * d), loop_cov, no_drift, u).consistent);
  // The same view one texture tile (4 m) further along: rejected.
  d.setZero();
  d(0) = 4.0;
  const ConsistencyCheck bad = check_loop_consistency(g, 0, 30, predicted * perturbation(d), loop_cov, no_drift, u);
  EXPECT_FALSE(bad.consistent) << bad.chi2;
  EXPECT_GT(bad.chi2, 100.0);
}

TEST(LoopConsistency, PredictionComesFromThePathNotFromUnoptimisedPoses) {
  // The poses of a graph that has not been optimised since its last loop edge disagree with its
  // edges; the prediction must follow the edges (what a later optimisation would converge to).
  PoseGraph g = chain(30, pose(0.4, 0, 0, 0, 0, 0.02));
  const Eigen::Isometry3d truth = g.pose(0).inverse() * g.pose(30);
  g.set_pose(30, g.pose(30) * pose(3.0, 0, 0, 0, 0, 0));
  RelativePoseUncertainty u;
  const auto path = u.between(g, 0, 30);
  ASSERT_TRUE(path);
  EXPECT_LT((path->T_from_to.matrix() - truth.matrix()).norm(), 1e-9);
  EXPECT_TRUE(check_loop_consistency(g, 0, 30, truth, Matrix6d::Identity() * 1e-4, {}, u).consistent);
}

TEST(LoopConsistency, DriftWidensTheGateWithTheOdometryLength) {
  const Eigen::Isometry3d step = pose(0.5, 0, 0, 0, 0, 0.01);
  RelativePoseUncertainty u;
  const Matrix6d loop_cov = Matrix6d::Identity() * 1e-4;
  ConsistencyGateOptions o;  // defaults: 0.5 % and 0.05 deg per metre
  auto shifted_by = [&](const PoseGraph& g, int to, double dx) {
    Vector6d d = Vector6d::Zero();
    d(0) = dx;
    return check_loop_consistency(g, 0, to, g.pose(0).inverse() * g.pose(to) * perturbation(d), loop_cov, o, u);
  };
  // Near-perfect edges: only the drift model widens the gate.
  const Matrix6d tiny = Matrix6d::Identity() * 1e-10;
  const PoseGraph short_chain = chain(20, step, {}, tiny), long_chain = chain(400, step, {}, tiny);
  const ConsistencyCheck near = shifted_by(short_chain, 20, 0.5), far = shifted_by(long_chain, 400, 0.5);
  EXPECT_NEAR(far.path.odometry_length_m, 200.0, 1e-9);
  // 1 m of drift sigma after 200 m: 0.5 m off is consistent there, not after 10 m.
  EXPECT_FALSE(near.consistent) << near.chi2;
  EXPECT_TRUE(far.consistent) << far.chi2;
  EXPECT_GE(far.path.covariance(0, 0), std::pow(0.005 * 200.0, 2));
  // A texture tile 6 m further on is still rejected after 200 m without a loop.
  EXPECT_FALSE(shifted_by(long_chain, 400, 6.0).consistent);
}

// A repeated scene with intact geometry (a repeating wall tile): PnP verifies it perfectly, only
// the graph can tell that the place is wrong.
TEST(GraphSlam, RepeatedSceneWithIntactGeometryIsRejectedByTheConsistencyGate) {
  const SyntheticWorldOptions w = short_lap_world();
  SyntheticSequence base = make_synthetic_sequence(w);
  append_repeated_scenes(base, 12, nullptr);
  auto run = [&](bool gate) {
    GraphSlamOptions o = options_for(w);
    o.consistency.enabled = gate;
    GraphSlam slam(o);
    for (const auto& kf : base.keyframes) slam.process(kf);
    return slam.loop_counts();
  };
  const LoopCounts with_gate = run(true);
  EXPECT_GT(with_gate.rejected_by_consistency, 0u);
  EXPECT_EQ(with_gate.accepted + with_gate.switched_off, 0u) << "a loop to the repeated scene entered the graph";
  // Without the gate the same hypotheses pass PnP and enter the graph: the test can fail.
  const LoopCounts without_gate = run(false);
  EXPECT_GT(without_gate.accepted + without_gate.switched_off, 0u);
  EXPECT_EQ(without_gate.rejected_by_consistency, 0u);
}
