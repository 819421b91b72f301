// `kestrel mission run FILE --out DIR` and `kestrel mission suite`.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <filesystem>

#include "kestrel/common/cli.h"
#include "kestrel/common/log.h"
#include "kestrel/mission/mission.h"

namespace kestrel::mission {
namespace {

// The flags `mission run` and `mission suite` share: they override what the mission files say.
struct Overrides {
  std::string pose_source, slam, resolution;
  double max_time = 0, rate = 0, map_every = 0;
  bool realtime = false;
  int width = 0, height = 0;

  // The caller lists "realtime" among its flags.
  static Overrides parse(cli::Args& args) {
    Overrides o;
    o.pose_source = args.get("pose-source", "");
    o.max_time = args.get_double("max-time", 0);
    o.realtime = args.flag("realtime");
    o.rate = args.get_double("rate", 0);
    o.slam = args.get("slam", "");
    o.map_every = args.get_double("map-every", 0);
    o.resolution = args.get("resolution", "");
    return o;
  }
  // After Args::reject_unknown(), so a misspelt flag is reported before a bad value.
  void validate() {
    if (rate < 0 || rate > 100) throw cli::UsageError("--rate must be in (0, 100] Hz");
    if (rate > 0 && !realtime) throw cli::UsageError("--rate needs --realtime");
    if (!slam.empty() && slam != "on" && slam != "off") throw cli::UsageError("--slam takes on or off");
    if (map_every != 0 && (map_every < 1 || map_every > 1000 || map_every != std::floor(map_every)))
      throw cli::UsageError("--map-every takes a whole number of frames in [1, 1000]");
    if (map_every > 0 && !realtime) throw cli::UsageError("--map-every needs --realtime");
    if (!resolution.empty()) {
      char tail = 0;
      if (std::sscanf(resolution.c_str(), "%dx%d%c", &width, &height, &tail) != 2 || width < 64 || height < 48 ||
          width > 4096 || height > 4096)
        throw cli::UsageError("--resolution takes WIDTHxHEIGHT, e.g. 320x240 (64x48 .. 4096x4096)");
    }
  }
  void apply(MissionSpec* spec, RunOptions* options) const {
    if (width > 0) {
      // Disparities scale with the image width (same field of view): keep the mission's depth range.
      const double scale = static_cast<double>(width) / spec->image_width;
      spec->max_disparity = std::max(16, 16 * static_cast<int>(std::ceil(spec->max_disparity * scale / 16.0)));
      spec->image_width = width;
      spec->image_height = height;
    }
    if (map_every > 0) spec->realtime.map_every_n_frames = static_cast<int>(map_every);
    if (!pose_source.empty()) spec->pose_source = pose_source;
    if (max_time > 0) spec->max_time_s = std::min(spec->max_time_s, max_time);
    if (!slam.empty()) spec->slam.enabled = slam == "on";
    options->realtime = realtime;
    options->realtime_rate_hz = rate;
  }
};

int run_one(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json", "quiet", "realtime"});
  if (args.positionals().size() != 1) throw cli::UsageError("expected one mission file");
  const std::string out = args.get("out", "out/" + std::filesystem::path(args.positionals()[0]).stem().string());
  const bool json = args.flag("json");
  const bool quiet = args.flag("quiet");
  Overrides overrides = Overrides::parse(args);
  args.reject_unknown();
  overrides.validate();
  MissionSpec spec = MissionSpec::load(args.positionals()[0]);
  RunOptions options;
  options.out_dir = out;
  options.quiet = json || quiet;
  overrides.apply(&spec, &options);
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
    if (r.realtime.enabled) {
      const RealtimeStats& rt = r.realtime;
      std::printf("  real time at %.0f Hz, %dx%d, mapper every %d-th frame + keyframes: %d frames expected, %d rendered,"
                  " VO took %d (%d dropped before it), depth computed for %d, mapper took %d of %d offered (%d dropped) -> %s\n",
                  rt.camera_rate_hz, spec.image_width, spec.image_height, rt.map_every_n_frames, rt.frames_expected,
                  rt.frames_rendered, rt.odometry.frames, rt.camera_dropped, rt.depth.frames, rt.mapping.frames,
                  rt.map_offered, rt.map_dropped, rt.kept_up ? "kept up" : "did NOT keep up");
      const auto& st = j["realtime"]["stages"];
      std::printf("  image stamp -> output, median / p95 ms:");
      for (const char* k : {"render", "stereo_depth", "odometry", "slam_keyframe", "mapping", "planning"})
        std::printf(" %s %.0f/%.0f", k, st[k]["latency_ms"]["median"].get<double>(),
                    st[k]["latency_ms"]["p95"].get<double>());
      std::printf("\n");
    }
    std::printf("  report: %s/report.json  pictures: %s/map.png %s/timing.png\n", out.c_str(), out.c_str(),
                out.c_str());
  }
  return r.passed ? cli::kOk : cli::kFailure;
}

int run_suite(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json", "realtime"});
  const std::string dir = args.get("missions", "config/missions");
  const std::string out = args.get("out", "out/suite");
  const bool json = args.flag("json");
  Overrides overrides = Overrides::parse(args);
  args.reject_unknown();
  overrides.validate();
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".yaml") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  nlohmann::json all = nlohmann::json::array();
  bool every = true;
  if (!json)
    std::printf("%-14s %-6s %-5s %7s %7s %7s %7s %4s %7s %8s %7s %5s %8s %8s %7s %7s%s\n", "mission", "result", "goal",
                "time_s", "flown_m", "optim_m", "clear_m", "coll", "ATE_m", "ATE_VO_m", "replans", "loops", "rebuilds",
                "lat_med", "lat_p95", "wall_s", overrides.realtime ? "  kept_up frames" : "");
  for (const auto& f : files) {
    MissionSpec spec = MissionSpec::load(f);
    RunOptions options;
    options.out_dir = out + "/" + spec.name;
    options.quiet = true;
    overrides.apply(&spec, &options);
    const MissionResult r = run_mission(spec, options);
    every = every && r.passed;
    all.push_back(r.to_json(spec));
    if (!json) {
      const nlohmann::json j = all.back();
      std::string kept_up;
      if (r.realtime.enabled)
        kept_up = std::string("  ") + (r.realtime.kept_up ? "yes" : "NO ") + "     " +
                  std::to_string(r.realtime.odometry.frames) + "/" + std::to_string(r.realtime.frames_expected);
      std::printf("%-14s %-6s %-5s %7.1f %7.1f %7.1f %7.2f %4d %7.3f %8.3f %7d %5s %8s %8.1f %8.1f %7.0f%s\n",
                  spec.name.c_str(), r.passed ? "pass" : "FAIL", r.reached_goal ? "yes" : "no", r.flight_time_s,
                  r.path_length_m, r.optimal_length_m, r.min_clearance_m, r.collisions, r.ate_rmse_m,
                  r.slam.ate_vo_rmse_m, r.replans, r.slam.enabled ? std::to_string(r.slam.loops_accepted).c_str() : "off",
                  r.slam.enabled ? std::to_string(r.slam.map_rebuilds).c_str() : "-",
                  j["latency_ms"]["median"].get<double>(), j["latency_ms"]["p95"].get<double>(), r.wall_time_s,
                  kept_up.c_str());
    }
    std::fflush(stdout);
  }
  if (json) std::printf("%s\n", nlohmann::json{{"missions", all}, {"all_passed", every}}.dump(2).c_str());
  return every ? cli::kOk : cli::kFailure;
}

}  // namespace
}  // namespace kestrel::mission

KESTREL_REGISTER_COMMAND("mission run", "fly a closed-loop simulated mission and write its report",
                         "kestrel mission run config/missions/X.yaml [--out DIR] [--json] [--max-time S]\n"
                         "        [--pose-source odometry|ground_truth] [--slam on|off] [--resolution WxH]\n"
                         "        [--realtime [--rate HZ] [--map-every N]]\n"
                         "Writes DIR/report.json (keys in docs/cli.md), estimate.tum, groundtruth.tum, map.bt,\n"
                         "map.png and timing.png. Exit 0 when the mission's pass criteria hold, 1 otherwise.\n"
                         "--realtime: the camera renders at the mission's rate (or --rate) on the wall clock while\n"
                         "the vehicle flies; the VO runs on every frame, depth + mapper + planner on SLAM keyframes,\n"
                         "loop corrections and every N-th frame (--map-every, default the mission's\n"
                         "realtime.map_every_n_frames); stale frames are dropped and counted per stage.",
                         kestrel::mission::run_one);
KESTREL_REGISTER_COMMAND("mission suite", "fly every mission of a folder and print a table",
                         "kestrel mission suite [--missions config/missions] [--out out/suite] [--max-time S] [--json]\n"
                         "        [--pose-source odometry|ground_truth] [--slam on|off] [--resolution WxH]\n"
                         "        [--realtime [--rate HZ] [--map-every N]]\n"
                         "Flies every mission with the same overrides as `mission run`; exit 0 when all pass.\n"
                         "With --realtime the table adds whether the pipeline kept up (VO frames / expected).",
                         kestrel::mission::run_suite);
