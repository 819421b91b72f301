// CLI: `kestrel slam optimize-g2o`, `kestrel plot slam-stats`, `kestrel bench slam`.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <string>
#include <nlohmann/json.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/graph_slam/graph_slam.h"
#include "kestrel/graph_slam/pose_graph.h"
#include "kestrel/graph_slam/synthetic.h"

namespace {

using namespace kestrel;
using namespace kestrel::graph_slam;

int run_optimize_g2o(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json", "robust", "verbose"});
  if (args.positionals().size() != 2) throw cli::UsageError("usage: kestrel slam optimize-g2o IN.g2o OUT.g2o [--json]");
  const std::string in = args.positionals()[0], out = args.positionals()[1];
  OptimizerOptions o;
  o.max_iterations = static_cast<int>(args.get_int("iterations", 100));
  const bool robust = args.flag("robust");
  o.loop_loss_scale = robust ? args.get_double("loss-scale", 1.0) : 0.0;
  o.loop_chi2_gate = robust ? args.get_double("chi2-gate", 16.81) : 0.0;
  o.verbose = args.flag("verbose");
  const bool json = args.flag("json");
  args.reject_unknown();
  std::vector<int> ids;
  PoseGraph graph = read_g2o(in, &ids);
  const OptimizationSummary s = graph.optimize(o);
  write_g2o(out, graph, &ids);
  if (json) {
    nlohmann::json j = {{"input", in},          {"output", out},
                        {"vertices", graph.num_nodes()}, {"edges", graph.num_edges()},
                        {"initial_chi2", s.initial_chi2}, {"final_chi2", s.final_chi2},
                        {"iterations", s.iterations}, {"ms", s.milliseconds},
                        {"converged", s.converged}, {"robust", robust},
                        {"loops_switched_off", s.loops_switched_off}, {"solver", "ceres LM, SPARSE_NORMAL_CHOLESKY"}};
    std::cout << j.dump() << std::endl;
  } else {
    std::printf("%zu vertices, %zu edges: chi2 %.6g -> %.6g in %d iterations, %.1f ms (%s)\n", graph.num_nodes(),
                graph.num_edges(), s.initial_chi2, s.final_chi2, s.iterations, s.milliseconds, s.message.c_str());
  }
  return cli::kOk;
}

int run_plot_stats(const std::vector<std::string>& argv) {
  cli::Args args(argv, {});
  if (args.positionals().size() != 1) throw cli::UsageError("usage: kestrel plot slam-stats stats.csv --out fig.png");
  const std::string out = args.require("out");
  args.reject_unknown();
  plot_statistics(read_statistics_csv(args.positionals()[0]), out);
  return cli::kOk;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

long rss_bytes() {
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == "VmRSS:") {
      long kb;
      in >> kb;
      return kb * 1024;
    }
    in.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
  }
  return -1;
}

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

struct DetectionRun {
  double median_ms = 0;
  double cpu_median_ms = 0;  // thread CPU time of the whole process() call (excludes waiting for a core)
  size_t loops = 0, rejected = 0, words = 0;
};

// Loop detection + verification time per keyframe (signature + filter + PnP), median over the
// last 10% of `nodes` keyframes.
DetectionRun detection_run(const SyntheticSequence& seq, const GraphSlamOptions& options) {
  GraphSlam slam(options);
  std::vector<double> t, cpu;
  for (size_t i = 0; i < seq.keyframes.size(); ++i) {
    const double c0 = thread_cpu_ms();
    const SlamOutput o = slam.process(seq.keyframes[i]);
    if (i >= seq.keyframes.size() * 9 / 10) {
      t.push_back(o.stats.signature_ms + o.stats.loop_closure_ms);
      cpu.push_back(thread_cpu_ms() - c0);
    }
  }
  DetectionRun r;
  r.median_ms = median(t);
  r.cpu_median_ms = median(cpu);
  for (const auto& e : slam.loop_events()) (e.accepted ? r.loops : r.rejected)++;
  r.words = slam.vocabulary().size();
  return r;
}

int run_bench_slam(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json"});
  const int nodes = static_cast<int>(args.get_int("nodes", 1000));
  const int memory_nodes = static_cast<int>(args.get_int("memory-nodes", 10000));
  const bool json = args.flag("json");
  args.reject_unknown();
  if (nodes < 50 || memory_nodes < 0) throw cli::UsageError("--nodes must be >= 50, --memory-nodes >= 0");
  if (!log::enabled(log::Level::kDebug)) log::set_level(log::Level::kWarn);  // per-loop lines would swamp the timing

  SyntheticWorldOptions w;
  w.keyframes_per_lap = 150;
  w.landmarks = 6000;
  w.laps = static_cast<double>(nodes) / w.keyframes_per_lap;
  const SyntheticSequence seq = make_synthetic_sequence(w);
  GraphSlamOptions o;
  o.camera = w.camera;
  o.optimize_on_loop = false;  // timed separately: this measures detection + verification
  const DetectionRun kestrel_run = detection_run(seq, o);  // default: exact blocked scan, best kernel
  GraphSlamOptions flann = o;  // baseline: the previous default, FLANN kd-tree index from the start
  flann.vocabulary.exact_search_max_words = 0;
  const DetectionRun baseline = detection_run(seq, flann);
  GraphSlamOptions sse2 = o;  // same exact search with the portable SSE2 kernel (AVX2 contribution)
  const bool has_sse2 = std::string(IncrementalVocabulary::simd_path()) != "scalar";
  if (has_sse2) sse2.vocabulary.kernel = "sse2";
  const DetectionRun sse2_run = has_sse2 ? detection_run(seq, sse2) : kestrel_run;

  // Memory at memory_nodes keyframes (optimisation off; dictionary and graph grow as in flight).
  double bytes_per_node = 0, total_bytes = 0, rss_delta = 0;
  size_t words = 0;
  if (memory_nodes > 0) {
    const long rss0 = rss_bytes();
    GraphSlam slam(o);
    SyntheticWorldOptions wm = w;
    wm.seed = 7;
    const int chunk = 500;
    for (int done = 0; done < memory_nodes; done += chunk) {
      wm.seed = 7 + done;
      wm.laps = static_cast<double>(std::min(chunk, memory_nodes - done)) / wm.keyframes_per_lap;
      const SyntheticSequence part = make_synthetic_sequence(wm);
      for (const auto& kf : part.keyframes) {
        Keyframe k = kf;
        k.id += done;
        k.stamp += 0.5 * done;
        k.covariance.setZero();  // chunks restart their odometry: use default sigmas
        slam.process(k);
      }
    }
    total_bytes = static_cast<double>(slam.memory_bytes());
    bytes_per_node = total_bytes / memory_nodes;
    rss_delta = static_cast<double>(rss_bytes() - rss0);
    words = slam.vocabulary().size();
  }
  const double ratio = kestrel_run.median_ms > 0 ? baseline.median_ms / kestrel_run.median_ms : 0;
  if (json) {
    nlohmann::json j;
    j["nodes"] = nodes;
    j["detection_verification_median_ms"] = kestrel_run.median_ms;
    j["search"] = std::string("exact blocked scan, ") + IncrementalVocabulary::simd_path();
    j["baseline"] = "FLANN kd-tree (4 trees, 256 checks) + exact tail scan (previous default)";
    j["baseline_median_ms"] = baseline.median_ms;
    j["process_cpu_median_ms"] = kestrel_run.cpu_median_ms;
    j["baseline_process_cpu_median_ms"] = baseline.cpu_median_ms;
    j["speedup_vs_baseline"] = ratio;
    j["sse2_median_ms"] = sse2_run.median_ms;
    j["sse2_process_cpu_median_ms"] = sse2_run.cpu_median_ms;
    j["vocabulary_words"] = kestrel_run.words;
    j["baseline_vocabulary_words"] = baseline.words;
    j["baseline_loops_accepted"] = baseline.loops;
    j["target_ms"] = 20.0;
    j["loops_accepted"] = kestrel_run.loops;
    j["loops_rejected"] = kestrel_run.rejected;
    j["simd_path"] = IncrementalVocabulary::simd_path();
    j["memory"] = {{"nodes", memory_nodes},
                   {"bytes_per_node", bytes_per_node},
                   {"total_bytes", total_bytes},
                   {"rss_delta_bytes", rss_delta},
                   {"vocabulary_words", words},
                   {"target_total_bytes", 1073741824.0}};
    std::cout << j.dump() << std::endl;
  } else {
    std::printf("loop detection + verification per keyframe at %d nodes: median %.3f ms (target < 20 ms), exact "
                "search, %s kernel, %zu words\n",
                nodes, kestrel_run.median_ms, IncrementalVocabulary::simd_path(), kestrel_run.words);
    std::printf("baseline (FLANN kd-tree, previous default): median %.3f ms, %zu words -> speed-up %.2fx\n",
                baseline.median_ms, baseline.words, ratio);
    std::printf("exact search with the sse2 kernel: median %.3f ms\n", sse2_run.median_ms);
    std::printf("thread CPU time per process() call, median: %.3f ms (baseline %.3f ms, sse2 %.3f ms)\n",
                kestrel_run.cpu_median_ms, baseline.cpu_median_ms, sse2_run.cpu_median_ms);
    std::printf("loops accepted %zu, rejected %zu; linear-scan kernel: %s\n", kestrel_run.loops, kestrel_run.rejected,
                IncrementalVocabulary::simd_path());
    if (memory_nodes > 0)
      std::printf("memory at %d nodes: %.0f B/node, %.1f MiB total (RSS delta %.1f MiB), %zu words\n", memory_nodes,
                  bytes_per_node, total_bytes / 1048576.0, rss_delta / 1048576.0, words);
  }
  return cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("slam optimize-g2o", "optimise a g2o SE(3) pose graph with Ceres",
                         "kestrel slam optimize-g2o IN.g2o OUT.g2o [--iterations 100] [--robust [--loss-scale 1]\n"
                         "    [--chi2-gate 16.81]] [--verbose] [--json]\n"
                         "Reads VERTEX_SE3:QUAT / EDGE_SE3:QUAT / FIX, fixes the first vertex unless FIX is given,\n"
                         "runs Levenberg-Marquardt and writes the optimised graph. chi2 as g2o defines it.\n"
                         "--robust: Cauchy loss + consistency gate on non-consecutive (loop) edges.",
                         run_optimize_g2o);
KESTREL_REGISTER_COMMAND("plot slam-stats", "plot per-node SLAM timings (CSV from kestrel slam run)",
                         "kestrel plot slam-stats stats.csv --out fig.png", run_plot_stats);
KESTREL_REGISTER_COMMAND("bench slam", "loop detection/verification time at 1000 nodes and memory at 10000 nodes",
                         "kestrel bench slam [--nodes 1000] [--memory-nodes 10000] [--json]\n"
                         "Synthetic keyframes (300 features, 64-D float descriptors). Default: exact blocked word\n"
                         "search (AVX2/SSE2). Baseline: the same pipeline with the FLANN kd-tree index (the previous\n"
                         "default); also the exact search forced to the SSE2 kernel. Deterministic (seeded world).",
                         run_bench_slam);
