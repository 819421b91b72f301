// `kestrel mission run FILE --out DIR` and `kestrel mission suite`.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <string>
#include <filesystem>

#include "kestrel/common/cli.h"
#include "kestrel/common/log.h"
#include "kestrel/mission/mission.h"

namespace kestrel::mission {
namespace {

int run_one(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json", "quiet", "realtime"});
  if (args.positionals().size() != 1) throw cli::UsageError("expected one mission file");
  const std::string out = args.get("out", "out/" + std::filesystem::path(args.positionals()[0]).stem().string());
  const bool json = args.flag("json");
  const std::string pose_source = args.get("pose-source", "");
  const double max_time = args.get_double("max-time", 0);
  const bool quiet = args.flag("quiet");
  const bool realtime = args.flag("realtime");
  const double rate = args.get_double("rate", 0);
  const std::string slam = args.get("slam", "");
  args.reject_unknown();
  if (rate < 0 || rate > 100) throw cli::UsageError("--rate must be in (0, 100] Hz");
  if (rate > 0 && !realtime) throw cli::UsageError("--rate needs --realtime");
  if (!slam.empty() && slam != "on" && slam != "off") throw cli::UsageError("--slam takes on or off");
  MissionSpec spec = MissionSpec::load(args.positionals()[0]);
  if (!pose_source.empty()) spec.pose_source = pose_source;
  if (max_time > 0) spec.max_time_s = max_time;
  if (!slam.empty()) spec.slam.enabled = slam == "on";
  RunOptions options;
  options.out_dir = out;
  options.quiet = json || quiet;
  options.realtime = realtime;
  options.realtime_rate_hz = rate;
  const MissionResult r = run_mission(spec, options);
  if (json) {
    std::printf("%s\n", r.to_json(spec).dump(2).c_str());
  } else {
    std::printf("mission %s: %s%s\n", spec.name.c_str(), r.passed ? "PASSED" : "FAILED",
                r.passed ? "" : (" (" + r.failure + ")").c_str());
    std::printf("  reached goal %s in %.1f s, flown %.1f m (optimal %.1f m), min clearance %.2f m, collisions %d\n",
                r.reached_goal ? "yes" : "no", r.flight_time_s, r.path_length_m, r.optimal_length_m,
                r.min_clearance_m, r.collisions);
    std::printf("  ATE %.3f m, replans %d, frames %zu, wall %.1f s\n", r.ate_rmse_m, r.replans, r.steps.size(),
                r.wall_time_s);
    if (r.slam.enabled)
      std::printf("  SLAM: %d nodes, loops accepted %d / rejected %d, map rebuilds %d, ATE VO %.3f m -> SLAM %.3f m"
                  " (optimised keyframes %.3f m)\n",
                  r.slam.nodes, r.slam.loops_accepted, r.slam.loops_rejected, r.slam.map_rebuilds, r.slam.ate_vo_rmse_m,
                  r.slam.ate_slam_rmse_m, r.slam.ate_keyframes_rmse_m);
    const nlohmann::json j = r.to_json(spec);
    std::printf("  latency image -> path median %.1f ms, p95 %.1f ms (stereo %.1f, VO %.1f, mapping %.1f, planning %.1f"
                " medians)\n",
                j["latency_ms"]["median"].get<double>(), j["latency_ms"]["p95"].get<double>(),
                j["stage_ms"]["stereo_depth"]["median"].get<double>(), j["stage_ms"]["odometry"]["median"].get<double>(),
                j["stage_ms"]["mapping"]["median"].get<double>(), j["stage_ms"]["planning"]["median"].get<double>());
    if (r.realtime.enabled)
      std::printf("  real time at %.0f Hz: %d frames expected, %d rendered, %d processed, %d dropped -> %s\n",
                  r.realtime.camera_rate_hz, r.realtime.frames_expected, r.realtime.frames_rendered, r.realtime.frames_processed,
                  r.realtime.frames_dropped, r.realtime.kept_up ? "kept up" : "did NOT keep up");
    std::printf("  report: %s/report.json  pictures: %s/map.png %s/timing.png\n", out.c_str(), out.c_str(),
                out.c_str());
  }
  return r.passed ? cli::kOk : cli::kFailure;
}

int run_suite(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json"});
  const std::string dir = args.get("missions", "config/missions");
  const std::string out = args.get("out", "out/suite");
  const bool json = args.flag("json");
  const double max_time = args.get_double("max-time", 0);
  args.reject_unknown();
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".yaml") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  nlohmann::json all = nlohmann::json::array();
  bool every = true;
  if (!json)
    std::printf("%-22s %-6s %-5s %8s %8s %9s %6s %7s %8s %6s\n", "mission", "result", "goal", "flown_m", "optim_m",
                "clear_m", "coll", "ATE_m", "ATE_VO_m", "loops");
  for (const auto& f : files) {
    MissionSpec spec = MissionSpec::load(f);
    if (max_time > 0) spec.max_time_s = std::min(spec.max_time_s, max_time);
    RunOptions options;
    options.out_dir = out + "/" + spec.name;
    options.quiet = true;
    const MissionResult r = run_mission(spec, options);
    every = every && r.passed;
    all.push_back(r.to_json(spec));
    if (!json)
      std::printf("%-22s %-6s %-5s %8.1f %8.1f %9.2f %6d %7.3f %8.3f %6s\n", spec.name.c_str(),
                  r.passed ? "pass" : "FAIL", r.reached_goal ? "yes" : "no", r.path_length_m, r.optimal_length_m,
                  r.min_clearance_m, r.collisions, r.ate_rmse_m, r.slam.ate_vo_rmse_m,
                  r.slam.enabled ? std::to_string(r.slam.loops_accepted).c_str() : "off");
    std::fflush(stdout);
  }
  if (json) std::printf("%s\n", nlohmann::json{{"missions", all}, {"all_passed", every}}.dump(2).c_str());
  return every ? cli::kOk : cli::kFailure;
}

}  // namespace
}  // namespace kestrel::mission

KESTREL_REGISTER_COMMAND("mission run", "fly a closed-loop simulated mission and write its report",
                         "kestrel mission run config/missions/X.yaml [--out DIR] [--json] [--max-time S]\n"
                         "        [--pose-source odometry|ground_truth] [--slam on|off] [--realtime [--rate HZ]]\n"
                         "Writes DIR/report.json (keys in docs/cli.md), estimate.tum, groundtruth.tum, map.bt,\n"
                         "map.png and timing.png. Exit 0 when the mission's pass criteria hold, 1 otherwise.\n"
                         "--realtime: the camera renders at the mission's rate (or --rate) on the wall clock while\n"
                         "the vehicle flies; the pipeline runs on its own threads and drops stale frames.",
                         kestrel::mission::run_one);
KESTREL_REGISTER_COMMAND("mission suite", "fly every mission of a folder and print a table",
                         "kestrel mission suite [--missions config/missions] [--out out/suite] [--max-time S] [--json]",
                         kestrel::mission::run_suite);
