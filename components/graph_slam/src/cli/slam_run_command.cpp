// `kestrel slam run`: stereo VO (components/stereo_odometry) + graph SLAM over a dataset folder.
// Built only when the datasets, stereo_depth (rectifier), stereo_odometry and evaluation
// libraries are part of the build.
#include <cstdio>
#include <iostream>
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

int run_slam(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json"});
  const std::string dir = args.require("dataset");
  const std::string out_path = args.require("out");
  const std::string stats_path = args.get("stats", "");
  const std::string map_path = args.get("save-map", "");
  const std::string gt_path = args.get("gt", "");  // TUM ground truth when the dataset has none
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
  if (!stats_path.empty()) slam.write_statistics_csv(stats_path);
  if (!map_path.empty()) slam.save(map_path);

  size_t accepted = 0, rejected = 0;
  for (const auto& e : slam.loop_events()) (e.accepted ? accepted : rejected)++;
  nlohmann::json j = {{"dataset", dir},       {"frames", frames},          {"vo_not_ok_frames", lost},
                      {"nodes", slam.num_nodes()}, {"signatures", slam.num_signatures()},
                      {"loops_accepted", accepted}, {"loops_rejected", rejected}, {"out", out_path}};
  const Trajectory gt = gt_path.empty() ? source->ground_truth() : read_trajectory(gt_path, TrajectoryFormat::kTum);
  if (!gt.empty() && est.size() >= 3) {
    Trajectory vo_keyframes;
    for (size_t i = 0; i < slam.num_nodes(); ++i)
      vo_keyframes.push_back({slam.node(static_cast<int>(i)).stamp, slam.node(static_cast<int>(i)).T_odom_base});
    j["ate_rmse_m"] = ate_rmse(gt, est);
    j["vo_ate_rmse_m"] = ate_rmse(gt, vo_keyframes);
  }
  if (json) {
    std::cout << j.dump() << std::endl;
  } else {
    std::printf("%zu frames, %zu keyframe nodes, loops accepted %zu / rejected %zu -> %s\n", frames, slam.num_nodes(),
                accepted, rejected, out_path.c_str());
    if (j.contains("ate_rmse_m"))
      std::printf("ATE (SE3-aligned, keyframes): SLAM %.4f m, VO only %.4f m\n", j["ate_rmse_m"].get<double>(),
                  j["vo_ate_rmse_m"].get<double>());
  }
  return cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("slam run", "stereo VO + graph SLAM with loop closure over a EuRoC/KITTI folder",
                         "kestrel slam run --dataset DIR --out traj.tum [--gt gt.tum] [--stats stats.csv] [--save-map map.bin] [--json]\n"
                         "Rectifies, runs kestrel's stereo VO, feeds its keyframes to graph SLAM, writes the optimised\n"
                         "keyframe trajectory (TUM). JSON: nodes, loops accepted/rejected, ATE (SE3) if ground truth.",
                         run_slam);
