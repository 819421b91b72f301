// Planning grid for the 3D D* Lite planner: per-cell occupancy cost in [0,1], safety-radius
// inflation maintained incrementally from changed cells only, and bounds that grow with the map.
//
// Frames and units: every metric quantity is in the `map` frame, metres. Two integer lattices:
//   * map cells   (resolution `map_resolution`): index m = OcTreeKey - 32768 per axis, i.e. the map
//     cell m covers [m*map_res, (m+1)*map_res) — exactly OctoMap's key layout at tree depth 16;
//   * planning cells (resolution `resolution` >= map_resolution): cell p covers [p*res, (p+1)*res).
// A map cell belongs to the planning cell that contains its centre. When the two resolutions
// differ, the planning cost is the maximum over the member map cells that are known (a planning
// cell with no known member has `unknown_cost`).
//
// A planning cell is *occupied* when its cost > occupied_threshold (thesis eq. 5.1) and *blocked*
// (impassable) when an occupied cell lies within `safety_radius` of it (centre-to-centre distance
// <= radius; the cell itself counts, so every occupied cell is blocked). Blocking is kept as a
// per-cell counter of occupied cells within the radius, so a change touches only the sphere around
// the cell that changed.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <queue>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace octomap {
class OcTree;
}

namespace kestrel::planning {

/// Integer cell coordinates on one of the lattices above.
struct Index3 {
  int x = 0, y = 0, z = 0;
  bool operator==(const Index3& o) const { return x == o.x && y == o.y && z == o.z; }
  bool operator!=(const Index3& o) const { return !(*this == o); }
};

/// Axis-aligned box of planning cells: lo inclusive, size cells per axis.
struct CellBox {
  Index3 lo;
  std::array<int, 3> size{0, 0, 0};
  bool empty() const { return size[0] <= 0 || size[1] <= 0 || size[2] <= 0; }
  bool contains(const Index3& c) const {
    return c.x >= lo.x && c.y >= lo.y && c.z >= lo.z && c.x < lo.x + size[0] && c.y < lo.y + size[1] &&
           c.z < lo.z + size[2];
  }
  size_t count() const { return empty() ? 0 : size_t(size[0]) * size[1] * size[2]; }
  bool operator==(const CellBox& o) const { return lo == o.lo && size == o.size; }
  bool operator!=(const CellBox& o) const { return !(*this == o); }
};

/// Sentinel cost of a map cell that became unknown again.
constexpr float kUnknownCost = -1.f;

/// One changed map cell, as an octree delta turns into. `cost` is the occupancy cost in [0,1]
/// (OctoMap: the occupancy probability) or kUnknownCost. Anything else (NaN, inf, out of range)
/// makes apply_changes throw kestrel::InputError naming the change.
struct CellChange {
  Index3 map_index;  ///< map-resolution index = OcTreeKey - 32768 per axis
  float cost = 0.f;

  /// From an OctoMap key (components of octomap::OcTreeKey).
  static CellChange from_key(uint16_t kx, uint16_t ky, uint16_t kz, float cost) {
    return {{int(kx) - 32768, int(ky) - 32768, int(kz) - 32768}, cost};
  }
  /// From a point in the map frame (metres) at the map resolution.
  static CellChange from_point(const Eigen::Vector3d& p_map, double map_resolution, float cost) {
    return {{int(std::floor(p_map.x() / map_resolution)), int(std::floor(p_map.y() / map_resolution)),
             int(std::floor(p_map.z() / map_resolution))},
            cost};
  }
};

struct GridOptions {
  double map_resolution = 0.2;     ///< m, resolution of incoming map cells (OctoMap resolution)
  double resolution = 0.2;         ///< m, planning cell edge; must be >= map_resolution
  double safety_radius = 1.4;      ///< m, clearance kept from occupied cells (thesis: 2 x 0.7 m vehicle)
  double occupied_threshold = 0.5; ///< cost > threshold => occupied (thesis eq. 5.1)
  double unknown_cost = 0.0;       ///< cost of cells with no knowledge; default optimistic (traversable)
  int grow_margin_cells = 8;       ///< extra cells added around a box the grid must grow to include
  /// Obstacle persistence, seconds of map time (the stamps passed to apply_changes): a planning
  /// cell that stops being occupied stays occupied (and inflating) until this long after, and an
  /// occupied value within that time renews it. Why: a thin structure (a 0.06 m plate in 0.1 m
  /// voxels) is hit by a few rays of some frames and seen through by most rays of the others, so
  /// its voxels flicker between occupied and free from one map update to the next; a plan made in
  /// a "free" instant routes through it. Holding what was seen occupied a moment ago is the planner's
  /// short-term memory (like the voxel decay of spatio-temporal voxel layers); the map itself stays
  /// as the sensor model says, so moving people still vanish from it within two updates and from
  /// the planner's grid this long after. Only batches with a stamp hold (without one the grid is the
  /// thesis' grid, cost = current occupancy); 0 = off.
  double obstacle_hold_s = 2.0;
};

/// Dense grid over a growing box. Cells are addressed by a linear id valid for the current
/// bounds(); ids change when the grid grows (consumers re-index when bounds() changes).
class PlanningGrid {
 public:
  explicit PlanningGrid(const GridOptions& options);

  const GridOptions& options() const { return options_; }
  double resolution() const { return options_.resolution; }
  const CellBox& bounds() const { return bounds_; }
  size_t num_cells() const { return bounds_.count(); }
  /// Monotone counter increased on every growth.
  uint64_t generation() const { return generation_; }

  bool contains(const Index3& c) const { return bounds_.contains(c); }
  size_t id(const Index3& c) const {
    return (size_t(c.z - bounds_.lo.z) * size_t(bounds_.size[1]) + size_t(c.y - bounds_.lo.y)) *
               size_t(bounds_.size[0]) +
           size_t(c.x - bounds_.lo.x);
  }
  Index3 coords(size_t id) const {
    const size_t nx = size_t(bounds_.size[0]), ny = size_t(bounds_.size[1]);
    return {int(id % nx) + bounds_.lo.x, int((id / nx) % ny) + bounds_.lo.y, int(id / (nx * ny)) + bounds_.lo.z};
  }
  /// Planning cell containing a map-frame point (metres).
  Index3 cell_of(const Eigen::Vector3d& p) const;
  /// Centre of a planning cell (map frame, metres).
  Eigen::Vector3d center(const Index3& c) const {
    return {(c.x + 0.5) * options_.resolution, (c.y + 0.5) * options_.resolution,
            (c.z + 0.5) * options_.resolution};
  }
  /// Planning cell that contains the centre of map cell `m`.
  Index3 planning_cell_of_map(const Index3& m) const;

  /// Effective cost in [0,1] (unknown => unknown_cost).
  float cost(size_t id) const { return cost_[id]; }
  bool occupied(size_t id) const { return cost_[id] > options_.occupied_threshold; }
  bool blocked(size_t id) const { return near_[id] != 0; }
  /// Number of occupied cells within the safety radius (including the cell itself).
  uint32_t occupied_within_radius(size_t id) const { return near_[id]; }
  const float* cost_data() const { return cost_.data(); }
  const uint32_t* near_data() const { return near_.data(); }
  /// Integer offsets (in planning cells) of the inflation sphere, nearest first.
  const std::vector<Index3>& sphere_offsets() const { return sphere_; }

  /// Grows the bounds (never shrinks) so `box` plus grow_margin_cells fits. Returns true if grown.
  /// `changed` receives old cells whose blocked state changed (only possible when unknown cells
  /// count as occupied).
  bool grow_to_include(const CellBox& box, std::vector<Index3>* changed = nullptr);
  bool grow_to_include(const Index3& c, int margin_cells, std::vector<Index3>* changed = nullptr);

  /// Applies a batch of changed map cells. Grows the grid when needed; updates costs and the
  /// inflation counters. Appends to `changed` (if non-null) every planning cell whose effective
  /// cost or blocked state changed — exactly what the search must re-examine.
  /// `stamp_s` (map time of the batch, seconds, e.g. the delta's header stamp) drives the obstacle
  /// hold: first every hold that expired by then is released (also for an empty batch), then cells
  /// that stop being occupied are held until stamp_s + obstacle_hold_s. NaN (the default) creates
  /// no holds and releases none; a stamp older than the newest seen counts as the newest.
  void apply_changes(const std::vector<CellChange>& changes, std::vector<Index3>* changed = nullptr,
                     double stamp_s = std::numeric_limits<double>::quiet_NaN());
  /// Planning cells currently occupied only because of the obstacle hold.
  size_t held_cells() const { return held_.size(); }

  /// Sets planning-cell costs directly (tests, synthetic worlds); NaN = unknown.
  void set_planning_costs(const std::vector<std::pair<Index3, float>>& cells, std::vector<Index3>* changed);

  /// Loads every leaf of an OcTree (occupancy probability as cost). The tree resolution must
  /// equal options().map_resolution (throws std::invalid_argument otherwise).
  void load_octree(const octomap::OcTree& tree, std::vector<Index3>* changed = nullptr);

  /// Recomputes the inflation counters from scratch (reference for tests; O(occupied * sphere)).
  std::vector<uint32_t> inflation_from_scratch() const;

 private:
  struct MapLayer {  // only when map_resolution < resolution
    CellBox box;     // in map cells
    std::vector<float> cost;  // NaN = unknown
  };
  void reallocate(const CellBox& nb);
  void inflate(const Index3& c, int delta, std::vector<Index3>* changed);
  float aggregate(const Index3& p) const;
  void set_effective(const Index3& p, float eff, std::vector<Index3>* changed);
  void set_cost(size_t i, const Index3& p, float eff, std::vector<Index3>* changed);
  void release_held(std::vector<Index3>* changed);
  static uint64_t pack(const Index3& p) {
    return (uint64_t(uint32_t(p.x) & 0x1FFFFF) << 42) | (uint64_t(uint32_t(p.y) & 0x1FFFFF) << 21) |
           uint64_t(uint32_t(p.z) & 0x1FFFFF);
  }
  bool aggregating() const { return aggregating_; }
  CellBox map_box_for(const CellBox& plan_box) const;

  GridOptions options_;
  bool aggregating_ = false;
  double ratio_ = 1.0;  // resolution / map_resolution
  CellBox bounds_;
  uint64_t generation_ = 0;
  std::vector<float> cost_;
  std::vector<uint32_t> near_;
  std::vector<Index3> sphere_;
  MapLayer layer_;
  std::vector<Index3>* pending_changed_ = nullptr;  // change sink while reallocating
  // Obstacle hold: held cells keep their last occupied cost in cost_; `cost` is what the map says
  // now (applied on release). The heap orders releases; entries whose time no longer matches the
  // cell's record (renewed or ended by a new occupied value) are skipped when popped.
  struct Hold {
    double until_s;
    float cost;
    Index3 cell;
  };
  std::unordered_map<uint64_t, Hold> held_;
  std::priority_queue<std::pair<double, uint64_t>, std::vector<std::pair<double, uint64_t>>,
                      std::greater<std::pair<double, uint64_t>>>
      releases_;
  double map_time_s_ = -std::numeric_limits<double>::infinity();  // newest stamp seen
  bool holding_ = false;  // the batch being applied has a stamp: cells may be held
};

}  // namespace kestrel::planning
