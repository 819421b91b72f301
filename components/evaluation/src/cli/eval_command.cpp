// `kestrel eval trajectory`: ATE / RPE / KITTI segment errors of an estimate against ground truth.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/evaluation/trajectory_metrics.h"
#include "kestrel/evaluation/trajectory_plot.h"

namespace {

using namespace kestrel;
using namespace kestrel::evaluation;

nlohmann::json stats_json(const ErrorStats& s) {
  return {{"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median}, {"std", s.std},
          {"min", s.min},   {"max", s.max},   {"sse", s.sse},       {"count", s.count}};
}

template <typename T, typename F>
T parse_or_usage(const std::string& text, F parse) {
  try {
    return parse(text);
  } catch (const std::invalid_argument& e) {
    throw cli::UsageError(e.what());
  }
}

int run_eval_trajectory(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json", "all-pairs"});
  const std::string gt_path = args.require("gt");
  const std::string est_path = args.require("est");
  const std::string format = args.get("format", "tum");
  const auto gt_format = parse_or_usage<TrajectoryFormat>(args.get("gt-format", format), parse_trajectory_format);
  const auto est_format =
      parse_or_usage<TrajectoryFormat>(args.get("est-format", format), parse_trajectory_format);
  const auto alignment = parse_or_usage<Alignment>(args.get("align", "se3"), parse_alignment);
  RpeOptions rpe;
  rpe.delta = args.get_double("delta", 10.0);
  rpe.unit = parse_or_usage<DeltaUnit>(args.get("delta-unit", "m"), parse_delta_unit);
  rpe.all_pairs = args.flag("all-pairs");
  AssociationOptions assoc;
  assoc.max_time_diff = args.get_double("max-diff", 0.01);
  assoc.by_index = gt_format == TrajectoryFormat::kKitti || est_format == TrajectoryFormat::kKitti;
  const std::string plot = args.get("plot", "");
  const bool json = args.flag("json");
  args.reject_unknown();
  if (!(rpe.delta > 0)) throw cli::UsageError("--delta must be > 0");

  const Trajectory gt = read_for_evaluation(gt_path, gt_format);
  const Trajectory est = read_for_evaluation(est_path, est_format);
  if (gt.empty()) throw InputError(gt_path, "", "trajectory has no poses");
  if (est.empty()) throw InputError(est_path, "", "trajectory has no poses");
  AssociatedTrajectories a;
  try {
    a = associate(gt, est, assoc);
  } catch (const std::invalid_argument& e) {
    throw InputError(est_path, "stamps", e.what());
  }
  if (a.ref.size() < 3) throw InputError(est_path, "stamps", "fewer than 3 poses associate with the ground truth");
  const ApeResult ape = compute_ape(a.ref, a.est, alignment);
  // RPE is invariant to an SE(3) alignment; with Sim(3) the scale-corrected estimate is used.
  const RpeResult r = compute_rpe(a.ref, alignment == Alignment::kSim3 ? ape.est_aligned : a.est, rpe);
  const KittiSegmentResult k =
      compute_kitti_segments(a.ref, alignment == Alignment::kSim3 ? ape.est_aligned : a.est);

  if (!plot.empty()) {
    char title[160];
    std::snprintf(title, sizeof title, "ATE rmse %.4f m (%s aligned), RPE rmse %.4f m / %.4g %s", ape.translation.rmse,
                  args.get("align", "se3").c_str(), r.translation.rmse, rpe.delta,
                  rpe.unit == DeltaUnit::kMeters ? "m" : "frames");
    PlotOptions po;
    po.title = title;
    plot_trajectories(plot, a.ref, ape.est_aligned, po);
  }

  if (json) {
    nlohmann::json j;
    j["gt"] = gt_path;
    j["est"] = est_path;
    j["associated_poses"] = a.ref.size();
    j["alignment"] = args.get("align", "se3");
    j["scale"] = ape.alignment.scale;
    j["ate"] = stats_json(ape.translation);
    j["ape_rotation_deg"] = stats_json(ape.rotation_deg);
    j["rpe"] = {{"delta", rpe.delta},
                {"delta_unit", rpe.unit == DeltaUnit::kMeters ? "m" : "frames"},
                {"all_pairs", rpe.all_pairs},
                {"pairs", r.pairs.size()},
                {"translation", stats_json(r.translation)},
                {"rotation_deg", stats_json(r.rotation_deg)}};
    j["kitti"] = {{"segments", k.segments}, {"t_err_percent", k.t_err_percent},
                  {"r_err_deg_per_m", k.r_err_deg_per_m}};
    j["path_length_m"] = path_length(a.ref);
    if (!plot.empty()) j["plot"] = plot;
    std::cout << j.dump() << std::endl;
  } else {
    std::printf("associated poses: %zu (gt %zu, est %zu), alignment %s, scale %.6f\n", a.ref.size(), gt.size(),
                est.size(), args.get("align", "se3").c_str(), ape.alignment.scale);
    std::printf("ATE  [m]   rmse %.6f  mean %.6f  median %.6f  std %.6f  min %.6f  max %.6f\n", ape.translation.rmse,
                ape.translation.mean, ape.translation.median, ape.translation.std, ape.translation.min,
                ape.translation.max);
    std::printf("RPE  [m]   rmse %.6f  mean %.6f  median %.6f  max %.6f  (%zu pairs, delta %g %s)\n",
                r.translation.rmse, r.translation.mean, r.translation.median, r.translation.max, r.pairs.size(),
                rpe.delta, rpe.unit == DeltaUnit::kMeters ? "m" : "frames");
    std::printf("RPE  [deg] rmse %.6f  mean %.6f  max %.6f\n", r.rotation_deg.rmse, r.rotation_deg.mean,
                r.rotation_deg.max);
    if (k.segments > 0)
      std::printf("KITTI      t_err %.4f %%  r_err %.6f deg/m  (%zu segments of 100..800 m)\n", k.t_err_percent,
                  k.r_err_deg_per_m, k.segments);
    else
      std::printf("KITTI      trajectory shorter than 100 m: no segment errors\n");
  }
  return cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "eval trajectory", "ATE/RPE/KITTI errors of an estimated trajectory against ground truth",
    "kestrel eval trajectory --gt GT --est EST [--format tum|kitti|euroc] [--gt-format F] [--est-format F]\n"
    "    [--align se3|sim3|none] [--delta 10] [--delta-unit m|frames] [--all-pairs] [--max-diff 0.01]\n"
    "    [--plot out.png] [--json]\n"
    "TUM/EuRoC: nearest-stamp association within --max-diff seconds; KITTI: index association.\n"
    "ATE after Umeyama alignment (default se3); RPE pairs along the estimate's path (evo semantics);\n"
    "KITTI segment errors over 100..800 m. Exit 3 on malformed trajectory files.",
    run_eval_trajectory);
