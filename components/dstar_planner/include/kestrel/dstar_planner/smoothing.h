// Path smoothing on the inflated planning grid: line-of-sight pruning of the grid path, then a
// centripetal Catmull-Rom spline through the pruned waypoints, sampled densely and checked.
// A spline piece between two waypoints that would enter a blocked cell is replaced by the
// straight (already checked) segment, so the output keeps the clearance of the grid path.
//
// "Clear" is decided at the planning-cell level, like the search: every cell a segment passes
// through (exact 3D voxel traversal, corners included) must be inside the grid and not blocked,
// i.e. its centre is farther than the safety radius from every occupied cell centre.
// All points are in the map frame, metres.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "kestrel/dstar_planner/grid.h"

namespace kestrel::planning {

struct SmoothingOptions {
  bool prune = true;             ///< line-of-sight pruning of the grid path
  bool spline = true;            ///< centripetal Catmull-Rom through the pruned waypoints
  double sample_spacing = 0.1;   ///< m between spline samples (<= resolution/2 is sensible)
};

struct SmoothedPath {
  std::vector<Eigen::Vector3d> raw;       ///< centres of the grid-path cells
  std::vector<Eigen::Vector3d> pruned;    ///< line-of-sight waypoints (subset of raw)
  std::vector<Eigen::Vector3d> smoothed;  ///< dense checked samples, first = raw.front(), last = raw.back()
  int spline_segments = 0;                ///< pieces kept as spline
  int fallback_segments = 0;              ///< pieces replaced by straight segments
};

/// True when the point's planning cell is inside the grid and not blocked.
bool point_clear(const PlanningGrid& grid, const Eigen::Vector3d& p);
/// True when every planning cell the segment a-b passes through is inside the grid and not blocked.
bool segment_clear(const PlanningGrid& grid, const Eigen::Vector3d& a, const Eigen::Vector3d& b);
/// Greedy line-of-sight pruning (keeps the first and last point).
std::vector<Eigen::Vector3d> prune_path(const PlanningGrid& grid, const std::vector<Eigen::Vector3d>& points);
/// Centripetal Catmull-Rom point on the piece p1..p2 at u in [0,1] (p0, p3 = neighbours).
Eigen::Vector3d catmull_rom(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                            const Eigen::Vector3d& p3, double u);
SmoothedPath smooth_path(const PlanningGrid& grid, const std::vector<Index3>& cells,
                         const SmoothingOptions& options = {});
double polyline_length(const std::vector<Eigen::Vector3d>& points);

}  // namespace kestrel::planning
