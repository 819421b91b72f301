// kestrel bench render: stereo pairs/s of the Embree renderer vs the naive baseline
// (every ray against every primitive, one thread), per shipped world.
#include <algorithm>
#include <chrono>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "kestrel/common/cli.h"
#include "kestrel/common/progress.h"
#include "kestrel/stereo_sim/renderer.h"
#include "kestrel/stereo_sim/world.h"
#include "sim_cli_common.h"

namespace {

using namespace kestrel;
using namespace kestrel::sim;

struct Config {
  const char* name;
  TraceMode mode;
  int threads;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int run_bench_render(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json", "rgb"});
  const bool json = args.flag("json");
  const long frames = args.get_int("frames", 9);
  const long naive_frames = args.get_int("naive-frames", 3);
  if (frames < 1 || naive_frames < 1) throw cli::UsageError("--frames and --naive-frames must be >= 1");
  const std::vector<std::string> names = cli_common::world_names_from_args(args);
  const StereoCalibration calib = cli_common::calibration_from_args(args);
  RenderOptions base = cli_common::render_options_from_args(args);
  args.reject_unknown();
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  const std::vector<Config> configs{{"naive_1t", TraceMode::kBruteForce, 1},
                                    {"embree_single_1t", TraceMode::kEmbreeSingle, 1},
                                    {"embree_stream_1t", TraceMode::kEmbreeStream, 1},
                                    {"embree_stream_2t", TraceMode::kEmbreeStream, 2}};
  nlohmann::json out_worlds = nlohmann::json::array();
  int native_width = 0;
  if (!json) {
    std::cout << "bench render: " << calib.width << "x" << calib.height << " stereo pairs/s (median of " << frames
              << " poses along each world's trajectory; naive: first " << naive_frames << "), " << cores
              << " hardware threads\n";
    std::cout << std::left << std::setw(16) << "world";
    for (const Config& c : configs) std::cout << std::right << std::setw(18) << c.name;
    std::cout << std::setw(12) << "x naive" << std::setw(14) << "diff px" << "\n";
  }
  for (const std::string& name : names) {
    const World world = World::load(resolve_world_path(name));
    std::vector<std::pair<Eigen::Isometry3d, double>> poses;
    if (world.trajectory().waypoints.size() >= 2) {
      const ScriptedTrajectory traj(world.trajectory());
      for (long k = 0; k < frames; ++k) {
        const double t = traj.duration() * (k + 0.5) / frames;
        poses.emplace_back(traj.pose(t), t);
      }
    } else {
      for (long k = 0; k < frames; ++k) poses.emplace_back(pose_from_xyz_ypr(world.start(), world.start_yaw()), 0.1 * k);
    }
    nlohmann::json entry{{"world", name}};
    double naive_s = 0.0, best_s = 0.0;
    cv::Mat naive_left, fast_left;
    for (const Config& c : configs) {
      RenderOptions o = base;
      o.mode = c.mode;
      o.threads = c.threads;
      StereoRenderer renderer(world, calib, o);
      native_width = renderer.embree_native_width();
      const size_t n = c.mode == TraceMode::kBruteForce ? std::min<size_t>(naive_frames, poses.size()) : poses.size();
      std::vector<double> times;
      renderer.render(poses[0].first, poses[0].second);  // warm-up (scene build, caches)
      for (size_t k = 0; k < n; ++k) {
        const auto t0 = std::chrono::steady_clock::now();
        const StereoFrame f = renderer.render(poses[k].first, poses[k].second);
        times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        if (k == 0 && c.mode == TraceMode::kBruteForce) naive_left = f.left.clone();
        if (k == 0 && c.threads == 2) fast_left = f.left.clone();
      }
      const double med = median(times);
      if (c.mode == TraceMode::kBruteForce) naive_s = med;
      best_s = med;
      entry[std::string(c.name) + "_pairs_per_s"] = 1.0 / med;
      entry[std::string(c.name) + "_median_ms"] = 1e3 * med;
    }
    const double differing = cv::countNonZero(naive_left != fast_left);
    entry["speedup_vs_naive"] = naive_s / best_s;
    entry["pixels_differing_from_naive"] = differing;
    entry["primitives"] = world.static_primitives().size() + world.people().size();
    if (!json) {
      std::cout << std::left << std::setw(16) << name << std::right << std::fixed << std::setprecision(2);
      for (const Config& c : configs) std::cout << std::setw(18) << entry[std::string(c.name) + "_pairs_per_s"].get<double>();
      std::cout << std::setw(11) << std::setprecision(1) << entry["speedup_vs_naive"].get<double>() << "x"
                << std::setw(14) << static_cast<long>(differing) << "\n";
    }
    out_worlds.push_back(entry);
  }
  if (json) {
    nlohmann::json j{{"bench", "render"},
                     {"width", calib.width},
                     {"height", calib.height},
                     {"baseline", "naive_1t (every ray vs every primitive, 1 thread)"},
                     {"frames", frames},
                     {"naive_frames", naive_frames},
                     {"hardware_threads", cores},
                     {"embree_native_packet_width", native_width},
                     {"worlds", out_worlds}};
    std::cout << j.dump() << std::endl;
  } else {
    std::cout << "Embree native packet width on this CPU: " << native_width
              << " (Embree selects its SSE2/SSE4.2/AVX/AVX2/AVX-512 kernels at run time)\n";
  }
  return cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("bench render", "stereo renderer speed: Embree vs naive baseline, 1 and 2 threads",
                         "kestrel bench render [--worlds a,b] [--frames 9] [--naive-frames 3] [--json]\n"
                         "  pairs/s (median) per shipped world for: naive_1t (baseline: every ray vs every\n"
                         "  primitive), embree_single_1t, embree_stream_1t, embree_stream_2t; plus the speed-up\n"
                         "  of the last over the baseline and how many left-image pixels differ from it\n"
                         KESTREL_SIM_CAMERA_OPTIONS,
                         run_bench_render);
