#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>

#include "kestrel/common/error.h"
#include "kestrel/evaluation/trajectory_metrics.h"
#include "kestrel/evaluation/trajectory_plot.h"

using namespace kestrel;
using namespace kestrel::evaluation;

namespace {

const std::string kEvoDir = "../shared/data/evo/";

bool file_exists(const std::string& p) { return std::filesystem::exists(p); }

// evo's stats.json from a result zip, via the unzip tool when present.
std::optional<nlohmann::json> evo_stats(const std::string& zip) {
  if (std::system("command -v unzip >/dev/null 2>&1") != 0) return std::nullopt;
  const std::string cmd = "unzip -p '" + zip + "' stats.json";
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return std::nullopt;
  std::string text;
  char buf[512];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
  if (pclose(f) != 0 || text.empty()) return std::nullopt;
  return nlohmann::json::parse(text);
}

void expect_rel(double actual, double expected, double rel = 1e-6) {
  EXPECT_NEAR(actual, expected, rel * std::abs(expected)) << "expected " << expected;
}

Trajectory random_walk(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> step(0.0, 0.3);
  Trajectory t;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (size_t i = 0; i < n; ++i) {
    StampedPose p;
    p.t = 0.1 * i;
    T.translation() += Eigen::Vector3d(1.0 + step(rng), step(rng), 0.2 * step(rng));
    T.linear() = (T.linear() * Eigen::AngleAxisd(0.05 * step(rng), Eigen::Vector3d::UnitZ())).matrix();
    p.T_world_body = T;
    t.push_back(p);
  }
  return t;
}

}  // namespace

TEST(EvaluationEvo, Kitti00ApeSe3MatchesEvo) {
  if (!file_exists(kEvoDir + "KITTI_00_gt.txt")) GTEST_SKIP() << "evo data absent";
  const auto gt = read_kitti_raw(kEvoDir + "KITTI_00_gt.txt");
  const auto est = read_kitti_raw(kEvoDir + "KITTI_00_ORB.txt");
  AssociationOptions ao;
  ao.by_index = true;
  const auto a = associate(gt, est, ao);
  ASSERT_EQ(a.ref.size(), 4541u);
  const ApeResult ape = compute_ape(a.ref, a.est, Alignment::kSe3);
  double rmse = 1.3034497145650266, mean = 1.1569971285389768, median = 1.065624769555848,
         max = 3.587949120678954, std_dev = 0.6002822693968323;
  if (auto s = evo_stats(kEvoDir + "res_files/orb_ape.zip")) {
    rmse = (*s)["rmse"];
    mean = (*s)["mean"];
    median = (*s)["median"];
    max = (*s)["max"];
    std_dev = (*s)["std"];
    expect_rel(ape.translation.min, (*s)["min"].get<double>());
    expect_rel(ape.translation.sse, (*s)["sse"].get<double>());
  }
  expect_rel(ape.translation.rmse, rmse);
  expect_rel(ape.translation.mean, mean);
  expect_rel(ape.translation.median, median);
  expect_rel(ape.translation.max, max);
  expect_rel(ape.translation.std, std_dev);
}

TEST(EvaluationEvo, Kitti00Rpe10mMatchesEvo) {
  if (!file_exists(kEvoDir + "KITTI_00_gt.txt")) GTEST_SKIP() << "evo data absent";
  const auto gt = read_kitti_raw(kEvoDir + "KITTI_00_gt.txt");
  const auto est = read_kitti_raw(kEvoDir + "KITTI_00_ORB.txt");
  RpeOptions o;
  o.delta = 10;
  o.unit = DeltaUnit::kMeters;
  const RpeResult r = compute_rpe(gt, est, o);
  EXPECT_EQ(r.pairs.size(), 353u);
  double rmse = 0.22626134329310163;
  if (auto s = evo_stats(kEvoDir + "res_files/orb_rpe.zip")) {
    rmse = (*s)["rmse"];
    expect_rel(r.translation.mean, (*s)["mean"].get<double>());
    expect_rel(r.translation.median, (*s)["median"].get<double>());
    expect_rel(r.translation.max, (*s)["max"].get<double>());
    expect_rel(r.translation.min, (*s)["min"].get<double>());
  }
  expect_rel(r.translation.rmse, rmse);
}

TEST(EvaluationEvo, TumDeskAssociatesByTime) {
  if (!file_exists(kEvoDir + "fr2_desk_ORB.txt")) GTEST_SKIP() << "evo data absent";
  const auto gt = read_trajectory(kEvoDir + "fr2_desk_groundtruth.txt", TrajectoryFormat::kTum);
  const auto est = read_trajectory(kEvoDir + "fr2_desk_ORB.txt", TrajectoryFormat::kTum);
  const auto a = associate(gt, est, {});
  EXPECT_GT(a.ref.size(), est.size() * 7 / 10);  // the ground truth has 55 gaps > 50 ms
  for (size_t i = 0; i < a.ref.size(); ++i) ASSERT_LE(std::abs(a.ref[i].t - a.est[i].t), 0.01);
  const auto ape = compute_ape(a.ref, a.est, Alignment::kSe3);
  // ORB-SLAM2 on fr2/desk is accurate to centimetres: a sanity bound, not a reference value.
  EXPECT_LT(ape.translation.rmse, 0.05);
  EXPECT_GT(ape.translation.rmse, 0.0);
}

TEST(Evaluation, UmeyamaRecoversSimilarity) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-5, 5);
  Similarity3 truth;
  truth.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  truth.t = Eigen::Vector3d(1, -2, 3);
  truth.scale = 2.5;
  std::vector<Eigen::Vector3d> src, dst;
  for (int i = 0; i < 50; ++i) {
    src.emplace_back(u(rng), u(rng), u(rng));
    dst.push_back(truth.scale * truth.R * src.back() + truth.t);
  }
  const auto s = umeyama_alignment(src, dst, true);
  EXPECT_NEAR(s.scale, 2.5, 1e-9);
  EXPECT_LT((s.R - truth.R).norm(), 1e-9);
  EXPECT_LT((s.t - truth.t).norm(), 1e-9);
  const auto se3 = umeyama_alignment(src, dst, false);
  EXPECT_DOUBLE_EQ(se3.scale, 1.0);
  EXPECT_LT((se3.R - truth.R).norm(), 1e-9);  // rotation is scale-independent
}

TEST(Evaluation, ApeZeroForTransformedCopyAndPositiveForNoise) {
  const Trajectory gt = random_walk(200, 1);
  Similarity3 S;
  S.R = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  S.t = Eigen::Vector3d(10, 5, 1);
  const Trajectory moved = transform_trajectory(gt, S);
  EXPECT_LT(compute_ape(gt, moved, Alignment::kSe3).translation.rmse, 1e-9);
  EXPECT_GT(compute_ape(gt, moved, Alignment::kNone).translation.rmse, 1.0);
  S.scale = 0.5;
  const Trajectory scaled = transform_trajectory(gt, S);
  EXPECT_GT(compute_ape(gt, scaled, Alignment::kSe3).translation.rmse, 0.5);
  EXPECT_LT(compute_ape(gt, scaled, Alignment::kSim3).translation.rmse, 1e-9);
  // RPE is invariant to a rigid transform of the estimate.
  RpeOptions o;
  o.delta = 5;
  o.unit = DeltaUnit::kFrames;
  EXPECT_LT(compute_rpe(gt, moved, o).translation.rmse, 1e-9);
  EXPECT_EQ(compute_rpe(gt, moved, o).pairs.size(), 39u);  // 0-5, 5-10, ..., 190-195
  o.all_pairs = true;
  EXPECT_EQ(compute_rpe(gt, moved, o).pairs.size(), 195u);
}

TEST(Evaluation, StatsMatchDefinitions) {
  const auto s = compute_stats({1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(30.0 / 4));
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(1.25));
  EXPECT_DOUBLE_EQ(s.sse, 30);
}

TEST(Evaluation, KittiSegmentsOfKnownDrift) {
  // Straight 1000 m line; the estimate over-travels 1% per metre: t_err = 1 %.
  Trajectory gt, est;
  for (int i = 0; i <= 1000; ++i) {
    StampedPose a, b;
    a.t = b.t = i;
    a.T_world_body.translation() = Eigen::Vector3d(i, 0, 0);
    b.T_world_body.translation() = Eigen::Vector3d(1.01 * i, 0, 0);
    gt.push_back(a);
    est.push_back(b);
  }
  const auto k = compute_kitti_segments(gt, est);
  EXPECT_GT(k.segments, 0u);
  EXPECT_NEAR(k.t_err_percent, 1.0, 0.02);
  EXPECT_NEAR(k.r_err_deg_per_m, 0.0, 1e-9);
}

TEST(Evaluation, AssociationDropsFarStamps) {
  Trajectory a = random_walk(10, 2), b = random_walk(10, 3);
  for (size_t i = 0; i < b.size(); ++i) b[i].t = a[i].t + (i % 2 == 0 ? 0.005 : 0.05);
  const auto r = associate(a, b, {});
  EXPECT_EQ(r.ref.size(), 5u);
  AssociationOptions far;
  far.max_time_diff = 0.001;
  EXPECT_THROW(associate(a, b, far), std::invalid_argument);
}

TEST(Evaluation, PlotWritesPngAndBadPathIsInputError) {
  const auto gt = random_walk(100, 4);
  const auto tmp = std::filesystem::temp_directory_path() / "kestrel_eval_plot.png";
  plot_trajectories(tmp.string(), gt, random_walk(100, 5));
  EXPECT_GT(std::filesystem::file_size(tmp), 1000u);
  std::filesystem::remove(tmp);
  EXPECT_THROW(plot_trajectories("/nonexistent-dir/x.png", gt, gt), InputError);
}

TEST(Evaluation, KittiRawReaderRejectsBadRows) {
  const auto bad = (std::filesystem::temp_directory_path() / "kestrel_eval_bad_kitti.txt").string();
  std::ofstream(bad) << "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n";
  try {
    read_kitti_raw(bad);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2);
  }
  std::ofstream(bad) << "1 0 0 0 0 1 0 0 0 0 nan 0\n";
  EXPECT_THROW(read_kitti_raw(bad), InputError);
  std::filesystem::remove(bad);
}

TEST(Evaluation, CliRejectsTruncatedFile) {
  const char* bin = std::getenv("KESTREL_BIN");
  if (!bin || !file_exists(bin)) GTEST_SKIP() << "kestrel binary not built";
  const auto dir = std::filesystem::temp_directory_path();
  const auto bad = (dir / "kestrel_eval_bad.txt").string();
  std::ofstream(bad) << "0 1 2 3 0 0 0 1\n1 1 2\n";
  const std::string cmd = std::string(bin) + " eval trajectory --gt " + bad + " --est " + bad + " 2>/dev/null";
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 3);
  std::filesystem::remove(bad);
}
