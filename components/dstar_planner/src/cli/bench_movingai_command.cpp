// kestrel bench movingai: optimality of the grid search on the Moving AI 3D benchmark.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>

#include <nlohmann/json.hpp>

#include "bench_util.h"
#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/common/progress.h"
#include "kestrel/dstar_planner/movingai.h"
#include "kestrel/dstar_planner/search.h"

namespace kp = kestrel::planning;
using kestrel::planning::bench::percentile;

namespace {

int run_bench_movingai(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  if (args.positionals().size() != 2) throw kestrel::cli::UsageError("expected MAP.3dmap SCEN.3dscen");
  const std::string map_path = args.positionals()[0], scen_path = args.positionals()[1];
  const long count = args.get_int("count", 0);
  const std::string search = args.get("search", "astar");
  const bool json = args.flag("json");
  if (search != "astar" && search != "dstar" && search != "both")
    throw kestrel::cli::UsageError("--search must be astar, dstar or both");
  if (count < 0) throw kestrel::cli::UsageError("--count must be >= 0");
  args.reject_unknown();

  const kp::VoxelMap map = kp::load_voxel_map(map_path);
  const auto all = kp::load_voxel_scenarios(scen_path);
  std::vector<kp::VoxelScenario> scen;
  if (count == 0 || size_t(count) >= all.size()) {
    scen = all;
  } else {  // evenly spread: the file is ordered by difficulty bucket
    for (long i = 0; i < count; ++i) scen.push_back(all[size_t(double(i) * double(all.size()) / double(count))]);
  }
  kp::PlanningGrid grid(kp::voxel_benchmark_grid_options());
  kp::fill_voxel_grid(map, &grid);
  kp::SearchOptions so;
  so.cost_scale = 0.0;
  so.allow_corner_cutting = false;  // the benchmark's move model
  kp::AStar astar(grid, so);
  kp::DStarLite dstar(grid, so);
  struct Stats {
    size_t matched = 0, run = 0;
    double max_err = 0;
    std::vector<double> ms;
    double expansions = 0;
    int first_mismatch_line = -1;
  };
  Stats sa, sd;
  auto record = [](Stats& s, const kp::SearchResult& r, const kp::VoxelScenario& sc, double ms) {
    ++s.run;
    s.ms.push_back(ms);
    s.expansions += double(r.expansions);
    const double err = r.status == kp::SearchStatus::kFound ? std::abs(r.cost - sc.optimal_cost) : INFINITY;
    s.max_err = std::max(s.max_err, err);
    if (err <= 1e-3) ++s.matched;
    else if (s.first_mismatch_line < 0) s.first_mismatch_line = sc.line;
  };
  kestrel::Progress progress("movingai", scen.size(), json);
  for (size_t i = 0; i < scen.size(); ++i) {
    const auto& sc = scen[i];
    if (!grid.contains(sc.start) || !grid.contains(sc.goal))
      throw kestrel::InputError(scen_path, "scenario", "start/goal outside the map", sc.line);
    if (search != "dstar") {
      const auto t = std::chrono::steady_clock::now();
      const auto r = astar.search(sc.start, sc.goal);
      record(sa, r, sc, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count());
    }
    if (search != "astar") {
      const auto t = std::chrono::steady_clock::now();
      dstar.set_goal(sc.goal);
      dstar.set_start(sc.start);
      const auto r = dstar.plan();
      record(sd, r, sc, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count());
    }
    progress.update(i + 1);
  }
  progress.finish();
  nlohmann::json j;
  j["map"] = map_path;
  j["scenarios"] = scen.size();
  j["move_model"] = "26-connected, costs 1/sqrt2/sqrt3, no corner cutting";
  bool ok = true;
  auto emit = [&](const char* name, const Stats& s) {
    if (s.run == 0) return;
    nlohmann::json k;
    k["matched"] = s.matched;
    k["run"] = s.run;
    k["match_rate"] = double(s.matched) / double(s.run);
    k["max_abs_error"] = s.max_err;
    k["median_ms"] = percentile(s.ms, 0.5);
    k["p95_ms"] = percentile(s.ms, 0.95);
    k["mean_expansions"] = s.expansions / double(s.run);
    if (s.first_mismatch_line >= 0) k["first_mismatch_line"] = s.first_mismatch_line;
    j[name] = k;
    ok = ok && s.matched == s.run;
    if (!json)
      std::cout << name << ": " << s.matched << "/" << s.run << " match the stored optimum within 1e-3 (max |err| "
                << s.max_err << "), median " << percentile(s.ms, 0.5) << " ms, p95 " << percentile(s.ms, 0.95)
                << " ms, mean expansions " << s.expansions / double(s.run) << "\n";
  };
  emit("astar", sa);
  emit("dstar_lite", sd);
  j["all_match"] = ok;
  if (json) std::cout << j.dump() << std::endl;
  return ok ? kestrel::cli::kOk : kestrel::cli::kFailure;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "bench movingai", "Moving AI 3D voxel benchmark: optimal-cost match rate and time per query",
    "kestrel bench movingai MAP.3dmap SCEN.3dscen [--count N] [--search astar|dstar|both] [--json]\n"
    "Runs every scenario (or N evenly spread ones) with the benchmark's move model (26-connected,\n"
    "1/sqrt2/sqrt3, no corner cutting) and counts costs within 1e-3 of the stored optimum.\n"
    "D* Lite is run from scratch per query (new goal). Exit 1 unless every scenario matches.\n"
    "JSON: map, scenarios, astar|dstar_lite{matched, run, match_rate, max_abs_error, median_ms, p95_ms,\n"
    "mean_expansions}, all_match.",
    run_bench_movingai);
