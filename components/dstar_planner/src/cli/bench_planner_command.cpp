// kestrel bench planner: (a) D* Lite replanning vs A* from scratch on a changing 40x40x10 m world;
// (b) the real FR-079 map: D* Lite + smoothing vs OMPL (RRT*, BIT*) at equal time budgets.
#include <octomap/OcTree.h>

#include <time.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <numeric>
#include <random>

#include <nlohmann/json.hpp>

#include "bench_util.h"
#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/common/progress.h"
#include "kestrel/dstar_planner/octree_io.h"
#include "kestrel/dstar_planner/planner.h"
#include "kestrel/dstar_planner/search.h"
#include "ompl_compare.h"

namespace kp = kestrel::planning;
namespace kb = kestrel::planning::bench;
using Clock = std::chrono::steady_clock;

namespace {

double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// CPU time of this thread: the machine is shared, so wall time includes other processes' load.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

struct Timer {
  Clock::time_point wall = Clock::now();
  double cpu = thread_cpu_ms();
};

struct Series {
  std::vector<double> ms, cpu_ms, expansions;
  void add(const Timer& t, size_t exp) {
    ms.push_back(ms_since(t.wall));
    cpu_ms.push_back(thread_cpu_ms() - t.cpu);
    expansions.push_back(double(exp));
  }
  void add_values(double wall, double cpu, double exp) {
    ms.push_back(wall);
    cpu_ms.push_back(cpu);
    expansions.push_back(exp);
  }
  nlohmann::json json() const {
    return {{"median_cpu_ms", kb::median(cpu_ms)}, {"p95_cpu_ms", kb::percentile(cpu_ms, 0.95)},
            {"median_wall_ms", kb::median(ms)}, {"p95_wall_ms", kb::percentile(ms, 0.95)},
            {"median_expansions", kb::median(expansions)}, {"samples", ms.size()}};
  }
};

// Box of map cells [lo, lo+size) with one cost.
void add_box(std::vector<kp::CellChange>* ch, kp::Index3 lo, kp::Index3 size, float cost, const kp::CellBox& clip) {
  for (int z = lo.z; z < lo.z + size.z; ++z)
    for (int y = lo.y; y < lo.y + size.y; ++y)
      for (int x = lo.x; x < lo.x + size.x; ++x)
        if (clip.contains({x, y, z})) ch->push_back({{x, y, z}, cost});
}

double cell_dist(const kp::Index3& a, const kp::Index3& b) {
  return std::sqrt(double(a.x - b.x) * (a.x - b.x) + double(a.y - b.y) * (a.y - b.y) + double(a.z - b.z) * (a.z - b.z));
}

nlohmann::json replanning_bench(int steps, double radius, double sensing_range, double lateral, unsigned seed,
                                bool quiet) {
  const double res = 0.2;
  kp::GridOptions go;
  go.map_resolution = go.resolution = res;
  go.safety_radius = radius;
  go.grow_margin_cells = 0;
  kp::PlanningGrid grid(go);
  const kp::CellBox world{{0, 0, 0}, {200, 200, 50}};  // 40 x 40 x 10 m
  grid.grow_to_include(world);
  std::mt19937 rng(seed);
  const kp::Index3 goal{190, 190, 25};
  kp::Index3 start{10, 10, 15};
  const double keep_clear = radius / res + 5;  // cells kept free around start and goal
  std::vector<kp::CellChange> init;
  add_box(&init, {0, 0, 0}, {200, 200, 1}, 0.95f, world);  // ground
  for (int k = 0; k < 60; ++k) {                            // static pillars
    const kp::Index3 lo{int(rng() % 190) + 5, int(rng() % 190) + 5, 0};
    if (cell_dist(lo, {start.x, start.y, 0}) < keep_clear + 5 || cell_dist(lo, {goal.x, goal.y, 0}) < keep_clear + 5)
      continue;
    add_box(&init, lo, {2 + int(rng() % 3), 2 + int(rng() % 3), 10 + int(rng() % 40)}, 0.9f, world);
  }
  grid.apply_changes(init);
  kp::SearchOptions so;
  kp::DStarLite dstar(grid, so);
  kp::DStarLiteLazy dstar_lazy(grid, so);
  kp::AStar astar(grid, so);
  kp::AStarLazy astar_lazy(grid, so);
  Timer t0;
  dstar.set_goal(goal);
  dstar.set_start(start);
  kp::SearchResult cur = dstar.plan();
  const double initial_ms = thread_cpu_ms() - t0.cpu;
  const size_t initial_exp = cur.expansions;
  Timer t1;
  dstar_lazy.set_goal(goal);
  dstar_lazy.set_start(start);
  dstar_lazy.plan();
  const double initial_lazy_ms = thread_cpu_ms() - t1.cpu;
  Series s_grid, s_d, s_dl, s_a, s_al, s_d_inv, s_a_inv, s_d_ok, s_a_ok;
  size_t mismatches = 0, unreachable = 0, replans = 0;
  std::vector<std::vector<kp::CellChange>> placed;
  kestrel::Progress progress("bench planner (a)", size_t(steps), quiet);
  for (int step = 0; step < steps && cur.status == kp::SearchStatus::kFound; ++step) {
    // The vehicle moves 1-2 cells (0.2-0.4 m) along its current path per update: ~10 Hz
    // replanning at 2-4 m/s.
    const size_t adv = std::min(cur.path.size() - 1, size_t(1 + rng() % 2));
    start = cur.path[adv];
    if (start == goal) break;
    // An obstacle appears near the path ahead, inside the stereo sensing range (thesis: 7-10 m),
    // beyond the safety radius from the vehicle.
    std::vector<kp::CellChange> ch;
    const size_t ahead = adv + size_t(keep_clear) + 2;
    const size_t range_end = std::min(cur.path.size() > 8 ? cur.path.size() - 8 : 0, adv + size_t(sensing_range / res));
    if (ahead < range_end) {
      const kp::Index3 c = cur.path[ahead + rng() % (range_end - ahead)];
      const kp::Index3 size{2 + int(rng() % 5), 2 + int(rng() % 5), 3 + int(rng() % 12)};
      const int off = int(std::lround(lateral / res));  // lateral offset from the path, uniform
      std::uniform_int_distribution<int> lat(-off, off);
      const kp::Index3 lo{c.x - size.x / 2 + lat(rng), c.y - size.y / 2 + lat(rng), c.z - size.z / 2 + lat(rng) / 2};
      const kp::Index3 mid{lo.x + size.x / 2, lo.y + size.y / 2, lo.z + size.z / 2};
      if (cell_dist(mid, start) > keep_clear + 8 && cell_dist(mid, goal) > keep_clear + 8) {
        std::vector<kp::CellChange> box;
        add_box(&box, lo, size, 0.97f, world);
        ch.insert(ch.end(), box.begin(), box.end());
        placed.push_back(box);
      }
    }
    if (!placed.empty() && rng() % 10 == 0) {  // an earlier obstacle goes away
      const size_t k = rng() % placed.size();
      for (auto c : placed[k]) { c.cost = 0.1f; ch.push_back(c); }
      placed.erase(placed.begin() + long(k));
    }
    std::vector<kp::Index3> changed;
    Timer tg;
    grid.apply_changes(ch, &changed);
    s_grid.add(tg, changed.size());
    bool invalidated = false;  // does the change block the remaining part of the current path?
    for (size_t k = adv; k < cur.path.size() && !invalidated; ++k) invalidated = grid.blocked(grid.id(cur.path[k]));

    Timer td;
    dstar.update_cells(changed);
    dstar.set_start(start);
    kp::SearchResult rd = dstar.plan();
    s_d.add(td, rd.expansions);

    Timer tdl;
    dstar_lazy.update_cells(changed);
    dstar_lazy.set_start(start);
    const kp::SearchResult rdl = dstar_lazy.plan();
    s_dl.add(tdl, rdl.expansions);

    Timer ta;
    const kp::SearchResult ra = astar.search(start, goal);
    s_a.add(ta, ra.expansions);

    Timer tal;
    const kp::SearchResult ral = astar_lazy.search(start, goal);
    s_al.add(tal, ral.expansions);

    ++replans;
    (invalidated ? s_d_inv : s_d_ok).add_values(s_d.ms.back(), s_d.cpu_ms.back(), s_d.expansions.back());
    (invalidated ? s_a_inv : s_a_ok).add_values(s_a.ms.back(), s_a.cpu_ms.back(), s_a.expansions.back());
    const bool same = rd.status == ra.status && rdl.status == ra.status && ral.status == ra.status &&
                      (ra.status != kp::SearchStatus::kFound ||
                       (std::abs(rd.cost - ra.cost) <= 1e-9 * ra.cost && std::abs(rdl.cost - ra.cost) <= 1e-9 * ra.cost &&
                        std::abs(ral.cost - ra.cost) <= 1e-9 * ra.cost));
    if (!same) ++mismatches;
    if (ra.status != kp::SearchStatus::kFound) ++unreachable;
    cur = rd;
    progress.update(size_t(step + 1));
  }
  progress.finish();
  nlohmann::json j;
  j["world"] = "40x40x10 m at 0.2 m (200x200x50 cells), ground + 60 pillars, obstacles appear near the path ahead";
  j["safety_radius_m"] = radius;
  j["replans"] = replans;
  j["cost_mismatches"] = mismatches;
  j["unreachable"] = unreachable;
  j["initial_plan_cpu_ms"] = initial_ms;
  j["initial_plan_lazy_cpu_ms"] = initial_lazy_ms;
  j["initial_expansions"] = initial_exp;
  j["sensing_range_m"] = sensing_range;
  j["grid_update"] = {{"median_cpu_ms", kb::median(s_grid.cpu_ms)}, {"p95_cpu_ms", kb::percentile(s_grid.cpu_ms, 0.95)},
                      {"median_changed_cells", kb::median(s_grid.expansions)}};
  j["dstar_lite_binary_heap"] = s_d.json();
  j["path_blocked_updates"] = {{"dstar_lite", s_d_inv.json()}, {"astar", s_a_inv.json()}};
  j["path_still_free_updates"] = {{"dstar_lite", s_d_ok.json()}, {"astar", s_a_ok.json()}};
  j["lateral_offset_m"] = lateral;
  j["dstar_lite_lazy_heap"] = s_dl.json();
  j["astar_binary_heap"] = s_a.json();
  j["astar_lazy_heap"] = s_al.json();
  const double dm = kb::median(s_d.cpu_ms), am = kb::median(s_a.cpu_ms);
  const double dp = kb::percentile(s_d.cpu_ms, 0.95), ap = kb::percentile(s_a.cpu_ms, 0.95);
  j["speedup_median_astar_over_dstar"] = dm > 0 ? am / dm : 0.0;
  j["speedup_p95_astar_over_dstar"] = dp > 0 ? ap / dp : 0.0;
  j["speedup_median_wall"] = kb::median(s_d.ms) > 0 ? kb::median(s_a.ms) / kb::median(s_d.ms) : 0.0;
  j["lazy_over_binary_dstar_median"] = dm > 0 ? kb::median(s_dl.cpu_ms) / dm : 0.0;
  j["lazy_over_binary_astar_median"] = am > 0 ? kb::median(s_al.cpu_ms) / am : 0.0;
  j["targets"] = {{"median_le_5ms", dm <= 5.0}, {"speedup_ge_10x", dm > 0 && am / dm >= 10.0}};
  return j;
}

nlohmann::json real_map_bench(const std::string& map_path, const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                              double radius, int trials, unsigned seed, bool quiet) {
  nlohmann::json j;
  std::unique_ptr<octomap::OcTree> tree;
  try {
    tree = kp::read_octree_file(map_path);
  } catch (const kestrel::InputError& e) {
    j["skipped"] = std::string("cannot read map: ") + e.what();
    return j;
  }
  kp::PlannerOptions o;
  o.grid.map_resolution = tree->getResolution();
  o.grid.resolution = 0.2;
  o.grid.safety_radius = radius;
  auto t = Clock::now();
  kp::Planner planner(o);
  planner.load_octree(*tree);
  planner.update_start(start);
  planner.set_goal(goal);
  const double load_ms = ms_since(t);
  const kp::PlanResult r = planner.plan();
  // Replan after the start moved one waypoint: what the vehicle pays per update.
  double replan_ms = 0;
  if (r.has_path() && r.raw_path.size() > 3) {
    planner.update_start(r.raw_path[3]);
    replan_ms = planner.plan().ms;
  }
  j["map"] = map_path;
  j["safety_radius_m"] = radius;
  j["resolution_m"] = o.grid.resolution;
  j["grid_cells"] = planner.grid().num_cells();
  j["load_and_inflate_ms"] = load_ms;
  j["dstar_lite"] = {{"status", kp::to_string(r.status)},
                     {"ms", r.ms},
                     {"search_ms", r.search_ms},
                     {"expansions", r.expansions},
                     {"cost", r.has_path() ? nlohmann::json(r.cost) : nlohmann::json(nullptr)},
                     {"raw_length_m", r.raw_length_m},
                     {"smoothed_length_m", r.length_m},
                     {"replan_after_move_ms", replan_ms},
                     {"start_used", {r.start_used.x(), r.start_used.y(), r.start_used.z()}},
                     {"goal_used", {r.goal_used.x(), r.goal_used.y(), r.goal_used.z()}}};
  if (!r.has_path()) {
    j["ompl"] = "skipped: D* Lite found no path";
    return j;
  }
  if (!kb::ompl_available()) {
    j["ompl"] = "skipped: built without OMPL (libompl-dev not found at configure time)";
    return j;
  }
  nlohmann::json runs = nlohmann::json::array();
  const double budgets_ms[] = {std::max(1.0, r.ms), 10.0 * std::max(1.0, r.ms), 1000.0};
  for (const char* name : {"rrtstar", "bitstar"})
    for (double b : budgets_ms) {
      runs.push_back(kb::run_ompl(planner.grid(), r.start_used, r.goal_used, name, b / 1000.0, trials,
                                  o.grid.resolution / 4, seed));
      if (!quiet) std::cerr << "  ompl " << name << " budget " << b << " ms done\n";
    }
  j["ompl"] = runs;
  return j;
}

int run_bench_planner(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json", "skip-real"});
  const bool json = args.flag("json");
  const int steps = int(args.get_int("steps", 200));
  const double radius = args.get_double("radius", 1.4);
  const double sensing = args.get_double("sensing-range", 8.0);
  const double lateral = args.get_double("lateral", 3.0);
  const unsigned seed = unsigned(args.get_int("seed", 1));
  const std::string map = args.get("map", "../shared/data/octomap/geb079.bt");
  const auto start = args.get_doubles("start", 3);
  const auto goal = args.get_doubles("goal", 3);
  const double map_radius = args.get_double("map-radius", 0.3);
  const int trials = int(args.get_int("trials", 5));
  const bool skip_real = args.flag("skip-real");
  args.reject_unknown();
  if (steps <= 0) throw kestrel::cli::UsageError("--steps must be > 0");

  nlohmann::json j;
  j["threads"] = 1;
  j["replanning"] = replanning_bench(steps, radius, sensing, lateral, seed, json);
  if (!skip_real) {
    const Eigen::Vector3d s = start.empty() ? Eigen::Vector3d(-5.0, 0.0, 1.0) : Eigen::Vector3d(start[0], start[1], start[2]);  // corridor
    const Eigen::Vector3d g = goal.empty() ? Eigen::Vector3d(20.0, -5.0, 1.0) : Eigen::Vector3d(goal[0], goal[1], goal[2]);
    j["real_map"] = real_map_bench(map, s, g, map_radius, trials, seed, json);
  }
  if (json) {
    std::cout << j.dump() << std::endl;
  } else {
    const auto& a = j["replanning"];
    std::cout << std::fixed << std::setprecision(3);
    std::cout << "(a) replanning, " << a["replans"] << " replans, radius " << radius << " m, cost mismatches "
              << a["cost_mismatches"] << "\n";
    for (const char* k : {"dstar_lite_binary_heap", "dstar_lite_lazy_heap", "astar_binary_heap", "astar_lazy_heap"})
      std::cout << "  " << std::setw(24) << std::left << k << " median " << a[k]["median_cpu_ms"].get<double>()
                << " ms  p95 " << a[k]["p95_cpu_ms"].get<double>() << " ms (CPU; wall median "
                << a[k]["median_wall_ms"].get<double>() << ")  median expansions "
                << a[k]["median_expansions"].get<double>() << "\n";
    for (const char* k : {"path_blocked_updates", "path_still_free_updates"})
      std::cout << "  " << k << " (" << a[k]["dstar_lite"]["samples"] << "): D* Lite median "
                << a[k]["dstar_lite"]["median_cpu_ms"].get<double>() << " ms, A* median "
                << a[k]["astar"]["median_cpu_ms"].get<double>() << " ms\n";
    std::cout << "  A*/D* Lite median ratio " << a["speedup_median_astar_over_dstar"].get<double>() << "x (p95 "
              << a["speedup_p95_astar_over_dstar"].get<double>() << "x), grid update median "
              << a["grid_update"]["median_cpu_ms"].get<double>() << " ms, initial D* plan "
              << a["initial_plan_cpu_ms"].get<double>() << " ms\n";
    if (j.contains("real_map")) std::cout << "(b) real map: " << j["real_map"].dump(2) << "\n";
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "bench planner", "D* Lite replanning vs A* from scratch; real-map D* Lite vs OMPL RRT*/BIT*",
    "kestrel bench planner [--steps 200] [--radius 1.4] [--sensing-range 8] [--lateral 3] [--seed 1]\n"
    "                      [--json]\n"
    "                      [--map ../shared/data/octomap/geb079.bt] [--start x,y,z] [--goal x,y,z]\n"
    "                      [--map-radius 0.3] [--trials 5] [--skip-real]\n"
    "(a) 40x40x10 m world at 0.2 m: obstacles appear near the path ahead (within the sensing range)\n"
    "    while the start moves 1-2 cells per step;\n"
    "    after each change D* Lite (binary and lazy heap) replans and A* (both heaps) searches from\n"
    "    scratch on the same grid and costs; median/p95 thread-CPU ms (and wall ms), expansions,\n"
    "    ratio. One thread.\n"
    "(b) the real map: D* Lite + smoothing, then OMPL RRT* and BIT* with a validity checker on the\n"
    "    same inflated grid, at budgets = D* time, 10x D* time and 1 s (median of --trials runs).",
    run_bench_planner);
