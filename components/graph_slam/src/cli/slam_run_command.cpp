// `kestrel slam run`: stereo VO (components/stereo_odometry) + graph SLAM over a dataset folder.
// Built only when the datasets, stereo_depth (rectifier), stereo_odometry and evaluation
// libraries are part of the build.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <optional>
#include <nlohmann/json.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/common/progress.h"
#include "kestrel/common/trajectory_io.h"
#include "kestrel/datasets/dataset.h"
#include "kestrel/evaluation/trajectory_metrics.h"
#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/stereo_depth/rectifier.h"
#include "kestrel/stereo_odometry/stereo_odometry.h"
#include "../vo_keyframe.h"

namespace {

using namespace kestrel;

double ate_rmse(const Trajectory& gt, const Trajectory& est) {
  evaluation::AssociationOptions ao;
  ao.max_time_diff = 0.02;
  const auto a = evaluation::associate(gt, est, ao);
  if (a.ref.size() < 3) return -1;
  return evaluation::compute_ape(a.ref, a.est, evaluation::Alignment::kSe3).translation.rmse;
}

// Ground-truth pose nearest in time to `t` (within max_dt seconds), for checking loop edges.
std::optional<Eigen::Isometry3d> gt_at(const Trajectory& gt, double t, double max_dt) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t, [](const StampedPose& p, double s) { return p.t < s; });
  const StampedPose* best = nullptr;
  if (it != gt.end()) best = &*it;
  if (it != gt.begin() && (!best || std::abs(std::prev(it)->t - t) < std::abs(best->t - t))) best = &*std::prev(it);
  if (!best || std::abs(best->t - t) > max_dt) return std::nullopt;
  return best->T_world_body;
}

// Every verified loop hypothesis compared with the ground-truth relative pose of its two nodes.
// A loop is false when its translation is off by more than max_translation_m or its rotation by
// more than max_rotation_deg: a wrong place match gives errors of metres, a correct one (PnP on
// stereo points) centimetres. "Entered the graph" = accepted or later switched off by the back
// end: the acceptance criterion (zero false loops) is judged on those, not on the final active set.
struct LoopCheck {
  size_t checked = 0, false_loops = 0, false_active = 0, unverifiable = 0;
  size_t consistency_rejected_true = 0, consistency_rejected_false = 0;  // the gate's own score
  double max_translation_error = 0, max_rotation_error_deg = 0;
  nlohmann::json false_list = nlohmann::json::array();
  nlohmann::json edges = nlohmann::json::array();
};

LoopCheck check_loops(const graph_slam::GraphSlam& slam, const Trajectory& gt, double max_translation_m,
                      double max_rotation_deg, const std::string& csv_path) {
  using graph_slam::LoopOutcome;
  std::ofstream csv;
  if (!csv_path.empty()) {
    csv.open(csv_path);
    if (!csv) throw InputError(csv_path, "", "cannot write the loop CSV");
    csv << "query_node,candidate_node,query_stamp,candidate_stamp,posterior,inliers,accepted,outcome,reason,"
           "consistency_chi2,prediction_sigma_m,path_edges,translation_error_m,rotation_error_deg,gt_distance_m,"
           "true_loop\n";
  }
  LoopCheck c;
  for (const auto& e : slam.loop_events()) {
    const auto& q = slam.node(e.query_node);
    const auto& k = slam.node(e.candidate_node);
    const auto Tq = gt_at(gt, q.stamp, 0.02), Tk = gt_at(gt, k.stamp, 0.02);
    double et = NAN, er = NAN, dist = NAN;
    if (Tq && Tk) {
      const Eigen::Isometry3d truth = Tk->inverse() * *Tq;
      const Eigen::Isometry3d err = truth.inverse() * e.T_candidate_query;
      et = err.translation().norm();
      er = Eigen::AngleAxisd(err.linear()).angle() * 180.0 / M_PI;
      dist = truth.translation().norm();
    }
    const bool known = Tq && Tk;
    const bool is_true = known && et <= max_translation_m && er <= max_rotation_deg;
    const bool entered = e.outcome == LoopOutcome::kAccepted || e.outcome == LoopOutcome::kSwitchedOff;
    if (entered) {
      if (!known) {
        ++c.unverifiable;
      } else {
        ++c.checked;
        c.max_translation_error = std::max(c.max_translation_error, et);
        c.max_rotation_error_deg = std::max(c.max_rotation_error_deg, er);
        if (!is_true) {
          ++c.false_loops;
          if (e.outcome == LoopOutcome::kAccepted) ++c.false_active;
          c.false_list.push_back({{"query", e.query_node}, {"candidate", e.candidate_node},
                                  {"outcome", graph_slam::to_string(e.outcome)},
                                  {"translation_error_m", et}, {"rotation_error_deg", er}});
        }
      }
      nlohmann::json edge = {{"query", e.query_node}, {"candidate", e.candidate_node},
                             {"outcome", graph_slam::to_string(e.outcome)}, {"inliers", e.inliers}};
      if (std::isfinite(e.consistency_chi2)) edge["consistency_chi2"] = e.consistency_chi2;
      if (known) {
        edge["translation_error_m"] = et;
        edge["rotation_error_deg"] = er;
        edge["true"] = is_true;
      }
      c.edges.push_back(edge);
    } else if (e.outcome == LoopOutcome::kRejectedByConsistency && known) {
      ++(is_true ? c.consistency_rejected_true : c.consistency_rejected_false);
    }
    if (csv.is_open())
      csv << e.query_node << ',' << e.candidate_node << ',' << std::setprecision(15) << q.stamp << ',' << k.stamp << ','
          << std::setprecision(6) << e.posterior << ',' << e.inliers << ',' << (e.accepted ? 1 : 0) << ','
          << graph_slam::to_string(e.outcome) << ",\"" << e.reason << "\"," << e.consistency_chi2 << ','
          << e.prediction_sigma_m << ',' << e.consistency_path_edges << ',' << et << ',' << er << ',' << dist << ','
          << (known ? (is_true ? 1 : 0) : -1) << '\n';
  }
  return c;
}

int run_slam(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json"});
  const std::string dir = args.require("dataset");
  const std::string out_path = args.require("out");
  const std::string stats_path = args.get("stats", "");
  const std::string map_path = args.get("save-map", "");
  const std::string gt_path = args.get("gt", "");  // TUM ground truth when the dataset has none
  const std::string vo_out_path = args.get("vo-out", "");
  const std::string loops_path = args.get("loops", "");
  const double loop_max_t = args.get_double("loop-max-error-m", 0.5);
  const double loop_max_r = args.get_double("loop-max-error-deg", 5.0);
  const bool json = args.flag("json");
  args.reject_unknown();

  auto source = datasets::open_stereo_source(dir, {});
  const stereo::Rectifier rectifier(source->calibration());
  const StereoCalibration& calib = rectifier.rectified_calibration();
  stereo_odometry::StereoOdometry vo(calib);
  graph_slam::GraphSlamOptions so;
  so.camera = {calib.fx, calib.fy, calib.cx, calib.cy};
  so.T_base_camera = vo.options().T_base_camera;
  graph_slam::GraphSlam slam(so);

  Trajectory vo_traj, keyframe_stamps;
  graph_slam::KeyframeCovariance since_keyframe;
  size_t frames = 0, lost = 0;
  Progress progress("slam run", source->stats().paired, json);
  while (auto sample = source->next()) {
    cv::Mat left, right;
    rectifier.rectify(sample->left, sample->right, &left, &right);
    const double t = sample->t_ns * 1e-9;
    const auto r = vo.process(t, left, right);
    ++frames;
    if (r.status != stereo_odometry::TrackingStatus::kOk) ++lost;
    since_keyframe.add(r);
    vo_traj.push_back({t, r.T_odom_base});
    if (r.is_keyframe) {
      slam.process(graph_slam::to_slam_keyframe(vo.last_keyframe(), since_keyframe.take(), r));
    }
    progress.update(frames);
  }
  progress.finish();
  if (source->error()) throw *source->error();
  if (slam.num_nodes() > 0) slam.optimize();

  Trajectory est;
  const auto poses = slam.poses();
  for (size_t i = 0; i < slam.num_nodes(); ++i) est.push_back({slam.node(static_cast<int>(i)).stamp, poses[i]});
  write_trajectory(out_path, est, TrajectoryFormat::kTum);
  Trajectory vo_keyframes;  // the same nodes before the graph corrected them (VO-only estimate)
  for (size_t i = 0; i < slam.num_nodes(); ++i)
    vo_keyframes.push_back({slam.node(static_cast<int>(i)).stamp, slam.node(static_cast<int>(i)).T_odom_base});
  if (!vo_out_path.empty()) write_trajectory(vo_out_path, vo_keyframes, TrajectoryFormat::kTum);
  if (!stats_path.empty()) slam.write_statistics_csv(stats_path);
  if (!map_path.empty()) slam.save(map_path);

  const graph_slam::LoopCounts counts = slam.loop_counts();
  const size_t accepted = counts.accepted, rejected = counts.hypotheses - counts.accepted;
  nlohmann::json j = {{"dataset", dir},
                      {"frames", frames},
                      {"vo_not_ok_frames", lost},
                      {"nodes", slam.num_nodes()},
                      {"signatures", slam.num_signatures()},
                      {"loop_hypotheses", counts.hypotheses},
                      {"loops_accepted", accepted},
                      {"loops_rejected", rejected},
                      {"loops_rejected_by_geometry", counts.rejected_by_geometry},
                      {"loops_rejected_by_consistency", counts.rejected_by_consistency},
                      {"loops_switched_off", counts.switched_off},
                      {"loops_entered_graph", counts.accepted + counts.switched_off},
                      {"consistency_chi2_threshold", so.consistency.enabled ? so.consistency.chi2_threshold : 0.0},
                      {"out", out_path}};
  const Trajectory gt = gt_path.empty() ? source->ground_truth() : read_trajectory(gt_path, TrajectoryFormat::kTum);
  if (!gt.empty() && est.size() >= 3) {
    j["ate_rmse_m"] = ate_rmse(gt, est);
    j["vo_ate_rmse_m"] = ate_rmse(gt, vo_keyframes);
    j["path_length_m"] = evaluation::path_length(gt);
  }
  if (!gt.empty()) {
    const LoopCheck c = check_loops(slam, gt, loop_max_t, loop_max_r, loops_path);
    j["loop_true_max_error_m"] = loop_max_t;
    j["loop_true_max_error_deg"] = loop_max_r;
    j["loops_checked"] = c.checked;
    j["loops_false"] = c.false_loops;
    j["loops_false_active"] = c.false_active;
    j["consistency_rejected_true"] = c.consistency_rejected_true;
    j["consistency_rejected_false"] = c.consistency_rejected_false;
    j["loop_edges"] = c.edges;
    j["loops_unverifiable"] = c.unverifiable;
    j["loop_max_translation_error_m"] = c.max_translation_error;
    j["loop_max_rotation_error_deg"] = c.max_rotation_error_deg;
    j["false_loops"] = c.false_list;
  } else if (!loops_path.empty()) {
    check_loops(slam, gt, loop_max_t, loop_max_r, loops_path);
  }
  if (json) {
    std::cout << j.dump() << std::endl;
  } else {
    std::printf("%zu frames, %zu keyframe nodes, loops accepted %zu / rejected %zu (geometry %zu, consistency %zu, "
                "switched off %zu) -> %s\n",
                frames, slam.num_nodes(), accepted, rejected, counts.rejected_by_geometry,
                counts.rejected_by_consistency, counts.switched_off, out_path.c_str());
    if (j.contains("ate_rmse_m"))
      std::printf("ATE (SE3-aligned, keyframes): SLAM %.4f m, VO only %.4f m\n", j["ate_rmse_m"].get<double>(),
                  j["vo_ate_rmse_m"].get<double>());
    if (j.contains("loops_false"))
      std::printf("loops that entered the graph vs ground truth: %zu checked, %zu false (> %.2f m or > %.1f deg)\n",
                  j["loops_checked"].get<size_t>(), j["loops_false"].get<size_t>(), loop_max_t, loop_max_r);
  }
  return cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("slam run", "stereo VO + graph SLAM with loop closure over a EuRoC/KITTI folder",
                         "kestrel slam run --dataset DIR --out traj.tum [--vo-out vo.tum] [--gt gt.tum] [--stats stats.csv]\n"
                         "    [--loops loops.csv] [--loop-max-error-m 0.5] [--loop-max-error-deg 5] [--save-map map.bin] [--json]\n"
                         "Rectifies, runs kestrel's stereo VO, feeds its keyframes to graph SLAM, writes the optimised\n"
                         "keyframe trajectory (TUM) and, with --vo-out, the same keyframes as the VO estimated them.\n"
                         "JSON: nodes, loops accepted/rejected (by geometry, by the consistency gate, switched off by the\n"
                         "back end), ATE (SE3) if ground truth; with ground truth every loop edge that entered the graph\n"
                         "is compared with the true relative pose (loop_edges[].true; loops_false = off by more than\n"
                         "the --loop-max-error limits). --loops: every verified hypothesis with its errors (CSV).",
                         run_slam);
