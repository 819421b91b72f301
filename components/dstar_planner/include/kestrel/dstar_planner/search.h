// Grid searches on a PlanningGrid: incremental 3D D* Lite (thesis Algorithm 2, with k_m) and
// A* from scratch (the baseline and the test oracle). Both use the same edge costs:
//
//   c(u,v) = |u - v| + cost_scale * (C(u) + C(v)) / 2          (thesis eq. 5.9)
//
// with |u - v| the Euclidean step length in metres on the 26-connected lattice (res, res*sqrt2,
// res*sqrt3), C the planning-cell cost in [0,1] and cost_scale in metres (default: one cell edge,
// so a fully uncertain pair of cells doubles the price of an axis step). c = +inf when u or v is
// blocked (occupied or inside the safety radius) and, unless corner cutting is allowed, when any
// cell of the box spanned by the move is blocked. Costs are symmetric, so Pred = Succ.
// Heuristic: octile 3D distance in metres (the exact free-space shortest path on the lattice),
// admissible and consistent because every edge costs at least its length.
//
// Paths are sequences of planning cells, start first, goal last.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "kestrel/dstar_planner/grid.h"
#include "kestrel/dstar_planner/priority_queue.h"

namespace kestrel::planning {

struct SearchOptions {
  double cost_scale = -1.0;             ///< m per unit of average cell cost; < 0 => grid resolution
  bool allow_corner_cutting = false;    ///< false: a diagonal move needs its whole bounding box free
  size_t max_expansions = 20'000'000;   ///< per plan() / search() call; bounds time on huge grids
};

enum class SearchStatus { kFound, kUnreachable, kExpansionLimit };
const char* to_string(SearchStatus s);

struct SearchResult {
  SearchStatus status = SearchStatus::kUnreachable;
  double cost = std::numeric_limits<double>::infinity();  ///< sum of edge costs along `path`
  std::vector<Index3> path;                               ///< planning cells, start..goal
  size_t expansions = 0;                                  ///< vertices popped and processed
};

/// Edge costs and neighbourhood of the 26-connected lattice over a grid (internal to the searches,
/// public for tests and benchmarks that need the exact same costs).
class EdgeModel {
 public:
  static constexpr int kDirs = 26;
  EdgeModel(const PlanningGrid& grid, const SearchOptions& options);
  /// Re-derives linear offsets after the grid grew.
  void sync();
  const PlanningGrid& grid() const { return grid_; }
  const Index3& dir(int d) const { return dirs_[d]; }
  ptrdiff_t offset(int d) const { return offsets_[d]; }
  /// Cost of the move from `u` to `v = u + dir(d)`; both must be inside the grid.
  double cost(size_t u, size_t v, int d) const {
    const uint32_t* near = grid_.near_data();
    if (near[u] | near[v]) return std::numeric_limits<double>::infinity();
    if (!corner_cutting_) {
      for (int k = extra_begin_[d]; k < extra_begin_[d + 1]; ++k)
        if (near[ptrdiff_t(u) + extra_offsets_[k]]) return std::numeric_limits<double>::infinity();
    }
    const float* c = grid_.cost_data();
    return length_[d] + half_scale_ * (double(c[u]) + double(c[v]));
  }
  /// Cost between two cells given by coordinates (+inf when not neighbours or outside the grid).
  double cost_between(const Index3& a, const Index3& b) const;
  double heuristic(const Index3& a, const Index3& b) const;
  int opposite(int d) const { return opposite_[d]; }

 private:
  const PlanningGrid& grid_;
  bool corner_cutting_;
  double half_scale_;
  double length_[kDirs];
  Index3 dirs_[kDirs];
  int opposite_[kDirs];
  ptrdiff_t offsets_[kDirs];
  int extra_begin_[kDirs + 1];
  std::vector<Index3> extra_cells_;
  std::vector<ptrdiff_t> extra_offsets_;
};

/// Incremental D* Lite (search from the goal towards the start, so the start may move).
/// Usage: set_goal(); set_start(); plan(); then repeatedly update_cells(changed) / set_start() /
/// plan(). The grid may grow in between: the search state is re-indexed automatically.
template <class Queue>
class DStarLiteT {
 public:
  DStarLiteT(const PlanningGrid& grid, const SearchOptions& options);
  /// New goal: forgets the search state.
  void set_goal(const Index3& goal);
  /// Current position cell. A change of start adds h(last, start) to k_m.
  void set_start(const Index3& start);
  /// Cells whose cost or blocked state changed (as reported by PlanningGrid); every edge touching
  /// their 3x3x3 neighbourhood is re-evaluated.
  void update_cells(const std::vector<Index3>& changed);
  /// ComputeShortestPath + path extraction.
  SearchResult plan();

  bool has_goal() const { return has_goal_; }
  const Index3& goal() const { return goal_; }
  const Index3& start() const { return start_; }
  double g(const Index3& c) const;
  double rhs(const Index3& c) const;
  double k_m() const { return k_m_; }
  size_t queue_size() const { return queue_.size(); }
  static const char* queue_name() { return Queue::kName; }
  /// Test hook, O(cells): number of violated D* Lite invariants (rhs = min over successors of
  /// c + g for every non-goal cell; a cell is queued iff it is locally inconsistent).
  size_t count_invariant_violations();

 private:
  double g_of(size_t i) const { return stamp_[i] == gen_ ? g_[i] : kInf; }
  double rhs_of(size_t i) const { return stamp_[i] == gen_ ? rhs_[i] : kInf; }
  void touch(size_t i) {
    if (stamp_[i] != gen_) { stamp_[i] = gen_; g_[i] = kInf; rhs_[i] = kInf; }
  }
  Key calc_key(size_t i, const Index3& c) const;
  void update_vertex(size_t i, const Index3& c);
  /// min over successors of c + g; optionally the direction and edge cost of the minimum.
  double best_successor(size_t i, const Index3& c, int* best_dir = nullptr, double* best_edge = nullptr) const;
  size_t compute_shortest_path(size_t limit, bool* limit_hit);
  /// Calls fn(id, coords, c(v,u)) for every predecessor v != goal with a finite edge to u.
  template <class Fn>
  void for_each_predecessor(size_t u, const Index3& cu, Fn&& fn);
  void sync_bounds();
  bool inside(const Index3& c) const { return grid_.contains(c); }

  static constexpr double kInf = std::numeric_limits<double>::infinity();
  const PlanningGrid& grid_;
  SearchOptions options_;
  EdgeModel edges_;
  CellBox bounds_;
  Queue queue_;
  std::vector<double> g_, rhs_;
  std::vector<uint32_t> stamp_;
  uint32_t gen_ = 1;
  Index3 goal_, start_, last_start_;
  size_t goal_id_ = 0;
  bool has_goal_ = false, has_start_ = false;
  double k_m_ = 0.0;
  std::vector<size_t> scratch_;
  std::vector<uint32_t> mark_;
  uint32_t mark_gen_ = 0;
};

/// A* from scratch on the same grid and costs (tie-break towards larger g).
template <class Queue>
class AStarT {
 public:
  AStarT(const PlanningGrid& grid, const SearchOptions& options);
  SearchResult search(const Index3& start, const Index3& goal);
  static const char* queue_name() { return Queue::kName; }

 private:
  const PlanningGrid& grid_;
  SearchOptions options_;
  EdgeModel edges_;
  CellBox bounds_;
  Queue queue_;
  std::vector<double> g_;
  std::vector<uint32_t> stamp_;
  std::vector<uint8_t> parent_;
  std::vector<uint32_t> closed_;
  uint32_t gen_ = 0;
};

using DStarLite = DStarLiteT<IndexedBinaryHeap>;
using DStarLiteLazy = DStarLiteT<LazyHeap>;
using AStar = AStarT<IndexedBinaryHeap>;
using AStarLazy = AStarT<LazyHeap>;

}  // namespace kestrel::planning
