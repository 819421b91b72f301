// Planner facade: the API the DDS adapter drives. Map frame, metres, seconds.
//
//   Planner planner(options);
//   planner.load_octree(tree);                 // or apply_changes(delta) as the map grows
//   planner.set_goal({20.5, 2.5, 4.5});
//   planner.update_start(T_map_base);          // every odometry update
//   planner.apply_changes(changed_cells);      // every octree delta
//   PlanResult r = planner.plan();             // replans incrementally (D* Lite)
//
// plan() never returns a stale path: every call re-validates against the current grid and
// reports one status. Fallback (documented in docs/planning.md): a goal or start cell that is
// occupied or inside the safety radius is replaced by the nearest free cell within
// `snap_radius`; the result then has status goal_in_obstacle / start_in_obstacle, a path, and
// `fallback_used = true` with the cell actually used. Without a free cell in reach the status
// is the same but the path is empty. The search is bounded by SearchOptions::max_expansions.
#pragma once

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "kestrel/dstar_planner/grid.h"
#include "kestrel/dstar_planner/search.h"
#include "kestrel/dstar_planner/smoothing.h"

namespace kestrel::planning {

enum class PlanStatus {
  kPathValid,        ///< path from the start to the goal, clearance kept
  kGoalUnreachable,  ///< no collision-free path exists in the grid
  kGoalInObstacle,   ///< goal occupied / inside the safety radius (see fallback_used)
  kStartInObstacle,  ///< start inside the safety radius (see fallback_used)
  kNoGoal,           ///< set_goal() was never called (or clear_goal())
  kNoStart,          ///< update_start() was never called
  kExpansionLimit,   ///< the search hit max_expansions; no path reported
};
const char* to_string(PlanStatus status);

enum class QueueKind { kBinaryHeap, kLazyHeap };

struct PlannerOptions {
  GridOptions grid;
  SearchOptions search;
  SmoothingOptions smoothing;
  QueueKind queue = QueueKind::kBinaryHeap;  ///< measured faster (docs/planning.md)
  double snap_radius = 2.0;    ///< m, how far the fallback looks for a free start/goal cell
  double domain_margin = 2.0;  ///< m, the grid always covers start and goal plus this margin
};

struct PlanResult {
  PlanStatus status = PlanStatus::kNoGoal;
  bool fallback_used = false;     ///< start and/or goal replaced by the nearest free cell
  Eigen::Vector3d start_used = Eigen::Vector3d::Zero();  ///< centre of the start cell searched from
  Eigen::Vector3d goal_used = Eigen::Vector3d::Zero();   ///< centre of the goal cell searched to
  std::vector<Eigen::Vector3d> raw_path;       ///< grid-path cell centres (map frame, m)
  std::vector<Eigen::Vector3d> pruned_path;    ///< line-of-sight waypoints
  std::vector<Eigen::Vector3d> smoothed_path;  ///< dense, clearance-checked spline samples
  double cost = std::numeric_limits<double>::infinity();  ///< search cost (eq. 5.9 units: m)
  double length_m = 0.0;       ///< length of smoothed_path
  double raw_length_m = 0.0;   ///< length of raw_path
  size_t expansions = 0;       ///< D* Lite vertex expansions in this call
  double search_ms = 0.0;      ///< time in the search (incl. path extraction)
  double ms = 0.0;             ///< whole plan() call
  int smoothing_fallback_segments = 0;
  bool has_path() const { return !smoothed_path.empty(); }
};

class Planner {
 public:
  explicit Planner(const PlannerOptions& options);
  ~Planner();
  Planner(const Planner&) = delete;
  Planner& operator=(const Planner&) = delete;

  /// Goal position in the map frame. Throws kestrel::InputError for non-finite values.
  void set_goal(const Eigen::Vector3d& goal_map);
  void clear_goal();
  /// Current vehicle position (map frame); D* Lite keeps its search and adds to k_m.
  void update_start(const Eigen::Vector3d& position_map);
  void update_start(const Eigen::Isometry3d& T_map_base) { update_start(Eigen::Vector3d(T_map_base.translation())); }
  /// Allocates the grid over the box [lo, hi] (map frame, metres) now, before flight. Growing the
  /// dense grid later costs O(cells of the whole grid) — every array is reallocated, and on
  /// ci_iron_tank one climb-driven growth of a 1.1 M-cell grid took 0.15-0.85 s in one plan step. A
  /// caller that knows the region the sensor can reach (world extent plus sensing range) reserves it
  /// once so that map deltas inside it never trigger a growth. Cells stay unknown; the grid may
  /// still grow beyond the box later. Throws kestrel::InputError for non-finite or inverted boxes.
  void reserve(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);
  /// A batch of changed map cells (an octree delta). `stamp_s`: its map time in seconds (the
  /// delta's stamp), which drives GridOptions::obstacle_hold_s; NaN = no hold (PlanningGrid::apply_changes).
  void apply_changes(const std::vector<CellChange>& changes,
                     double stamp_s = std::numeric_limits<double>::quiet_NaN());
  /// Every leaf of a whole tree (its resolution must equal options.grid.map_resolution).
  void load_octree(const octomap::OcTree& tree);
  PlanResult plan();

  const PlanningGrid& grid() const;
  const PlannerOptions& options() const { return options_; }
  const char* queue_name() const;

 private:
  struct Impl;
  bool snap(const Index3& c, Index3* out) const;
  void cover(const Eigen::Vector3d& p);  // grow the grid to hold p plus domain_margin
  PlannerOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kestrel::planning
