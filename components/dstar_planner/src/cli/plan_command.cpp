// kestrel plan: one plan on a saved OctoMap (D* Lite + smoothing), CSV of the smoothed path.
#include <octomap/OcTree.h>

#include <chrono>
#include <fstream>
#include <iomanip>
#include <iostream>

#include <nlohmann/json.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/dstar_planner/octree_io.h"
#include "kestrel/dstar_planner/planner.h"

namespace kp = kestrel::planning;

namespace {

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

int run_plan(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string map_path = args.require("map");
  const auto start = args.get_doubles("start", 3);
  const auto goal = args.get_doubles("goal", 3);
  const std::string out = args.require("out");
  const std::string raw_out = args.get("raw-out", "");
  const bool json = args.flag("json");
  kp::PlannerOptions o;
  o.grid.safety_radius = args.get_double("radius", 1.4);
  o.grid.resolution = args.get_double("resolution", 0.2);
  const std::string unknown = args.get("unknown", "free");
  if (unknown != "free" && unknown != "occupied")
    throw kestrel::cli::UsageError("--unknown must be free or occupied");
  o.grid.unknown_cost = unknown == "free" ? 0.0 : 1.0;
  o.snap_radius = args.get_double("snap-radius", 2.0);
  const std::string queue = args.get("queue", "binary");
  if (queue != "binary" && queue != "lazy") throw kestrel::cli::UsageError("--queue must be binary or lazy");
  o.queue = queue == "lazy" ? kp::QueueKind::kLazyHeap : kp::QueueKind::kBinaryHeap;
  o.search.allow_corner_cutting = args.flag("corner-cutting");
  args.reject_unknown();
  if (!(o.grid.safety_radius >= 0)) throw kestrel::cli::UsageError("--radius must be >= 0");

  const auto t0 = std::chrono::steady_clock::now();
  const auto tree = kp::read_octree_file(map_path);
  o.grid.map_resolution = tree->getResolution();
  if (o.grid.resolution < o.grid.map_resolution)
    throw kestrel::cli::UsageError("--resolution must be >= the map resolution " +
                                   std::to_string(o.grid.map_resolution));
  kp::Planner planner(o);
  planner.load_octree(*tree);
  planner.update_start(Eigen::Vector3d(start[0], start[1], start[2]));
  planner.set_goal(Eigen::Vector3d(goal[0], goal[1], goal[2]));
  const double load_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const kp::PlanResult r = planner.plan();

  auto write_csv = [](const std::string& path, const std::vector<Eigen::Vector3d>& pts) {
    std::ofstream f(path);
    if (!f) throw kestrel::InputError(path, "out", "cannot write");
    f << "x,y,z\n" << std::setprecision(6) << std::fixed;
    for (const auto& p : pts) f << p.x() << ',' << p.y() << ',' << p.z() << '\n';
  };
  write_csv(out, r.smoothed_path);
  if (!raw_out.empty()) write_csv(raw_out, r.raw_path);

  nlohmann::json j;
  j["status"] = kp::to_string(r.status);
  j["has_path"] = r.has_path();
  j["fallback_used"] = r.fallback_used;
  j["cost"] = r.has_path() ? nlohmann::json(r.cost) : nlohmann::json(nullptr);
  j["length_m"] = r.length_m;
  j["raw_length_m"] = r.raw_length_m;
  j["ms"] = r.ms;
  j["search_ms"] = r.search_ms;
  j["load_ms"] = load_ms;
  j["expansions"] = r.expansions;
  j["waypoints"] = r.smoothed_path.size();
  j["pruned_waypoints"] = r.pruned_path.size();
  j["smoothing_fallback_segments"] = r.smoothing_fallback_segments;
  j["start_used"] = vec(r.start_used);
  j["goal_used"] = vec(r.goal_used);
  j["grid_cells"] = planner.grid().num_cells();
  j["queue"] = planner.queue_name();
  if (json) {
    std::cout << j.dump() << std::endl;
  } else {
    std::cout << "status " << j["status"].get<std::string>() << (r.fallback_used ? " (fallback)" : "")
              << "  cost " << r.cost << "  length " << r.length_m << " m (grid " << r.raw_length_m << " m)  "
              << r.smoothed_path.size() << " samples, " << r.pruned_path.size() << " waypoints\n"
              << "plan " << r.ms << " ms (search " << r.search_ms << " ms, " << r.expansions
              << " expansions), map load+grid " << load_ms << " ms, " << planner.grid().num_cells()
              << " cells\n";
  }
  return r.has_path() ? kestrel::cli::kOk : kestrel::cli::kFailure;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "plan", "3D D* Lite path on an OctoMap (.bt/.ot), smoothed, clearance-checked",
    "kestrel plan --map M.bt|M.ot --start x,y,z --goal x,y,z --out path.csv [--json]\n"
    "             [--radius 1.4] [--resolution 0.2] [--unknown free|occupied] [--snap-radius 2.0]\n"
    "             [--queue binary|lazy] [--corner-cutting] [--raw-out grid_path.csv]\n"
    "Writes x,y,z (map frame, m) per smoothed waypoint. Exit 0 when a path was found (status may\n"
    "be goal_in_obstacle/start_in_obstacle with fallback_used), 1 when there is no path.\n"
    "JSON keys: status, has_path, fallback_used, cost, length_m, raw_length_m, ms, search_ms,\n"
    "load_ms, expansions, waypoints, pruned_waypoints, smoothing_fallback_segments, start_used,\n"
    "goal_used, grid_cells, queue.",
    run_plan);
