#include "kestrel/dstar_planner/search.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace kestrel::planning {

const char* to_string(SearchStatus s) {
  switch (s) {
    case SearchStatus::kFound: return "found";
    case SearchStatus::kUnreachable: return "unreachable";
    case SearchStatus::kExpansionLimit: return "expansion_limit";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// EdgeModel

namespace {
constexpr double kHeuristicScale = 1.0 - 1e-9;
}

EdgeModel::EdgeModel(const PlanningGrid& grid, const SearchOptions& options)
    : grid_(grid), corner_cutting_(options.allow_corner_cutting) {
  const double res = grid.resolution();
  const double scale = options.cost_scale < 0 ? res : options.cost_scale;
  half_scale_ = 0.5 * scale;
  int d = 0;
  extra_begin_[0] = 0;
  for (int z = -1; z <= 1; ++z)
    for (int y = -1; y <= 1; ++y)
      for (int x = -1; x <= 1; ++x) {
        if (x == 0 && y == 0 && z == 0) continue;
        dirs_[d] = {x, y, z};
        const int n = std::abs(x) + std::abs(y) + std::abs(z);
        length_[d] = res * (n == 1 ? 1.0 : n == 2 ? std::sqrt(2.0) : std::sqrt(3.0));
        // Cells of the move's bounding box other than its two ends (no-corner-cutting rule).
        for (int ez = std::min(0, z); ez <= std::max(0, z); ++ez)
          for (int ey = std::min(0, y); ey <= std::max(0, y); ++ey)
            for (int ex = std::min(0, x); ex <= std::max(0, x); ++ex) {
              if ((ex == 0 && ey == 0 && ez == 0) || (ex == x && ey == y && ez == z)) continue;
              extra_cells_.push_back({ex, ey, ez});
            }
        extra_begin_[d + 1] = int(extra_cells_.size());
        ++d;
      }
  for (int a = 0; a < kDirs; ++a)
    for (int b = 0; b < kDirs; ++b)
      if (dirs_[a].x == -dirs_[b].x && dirs_[a].y == -dirs_[b].y && dirs_[a].z == -dirs_[b].z) opposite_[a] = b;
  sync();
}

void EdgeModel::sync() {
  const ptrdiff_t nx = grid_.bounds().size[0], nxy = nx * grid_.bounds().size[1];
  for (int d = 0; d < kDirs; ++d) offsets_[d] = dirs_[d].x + dirs_[d].y * nx + dirs_[d].z * nxy;
  extra_offsets_.resize(extra_cells_.size());
  for (size_t k = 0; k < extra_cells_.size(); ++k)
    extra_offsets_[k] = extra_cells_[k].x + extra_cells_[k].y * nx + extra_cells_[k].z * nxy;
}

double EdgeModel::cost_between(const Index3& a, const Index3& b) const {
  if (!grid_.contains(a) || !grid_.contains(b)) return std::numeric_limits<double>::infinity();
  const Index3 diff{b.x - a.x, b.y - a.y, b.z - a.z};
  for (int d = 0; d < kDirs; ++d)
    if (dirs_[d] == diff) return cost(grid_.id(a), grid_.id(b), d);
  return std::numeric_limits<double>::infinity();
}

double EdgeModel::heuristic(const Index3& a, const Index3& b) const {
  int d[3] = {std::abs(a.x - b.x), std::abs(a.y - b.y), std::abs(a.z - b.z)};
  std::sort(d, d + 3);  // d[0] <= d[1] <= d[2]
  // Deflated by 1e-9: in free space the octile distance is exact, and a heuristic that exceeds
  // the summed edge costs by one rounding step would let D* Lite stop before a tied cell on the
  // path is consistent. Scaling a consistent heuristic by < 1 keeps it consistent.
  return kHeuristicScale * grid_.resolution() *
         (std::sqrt(3.0) * d[0] + std::sqrt(2.0) * (d[1] - d[0]) + double(d[2] - d[1]));
}

// ---------------------------------------------------------------------------------------------
// D* Lite

template <class Q>
DStarLiteT<Q>::DStarLiteT(const PlanningGrid& grid, const SearchOptions& options)
    : grid_(grid), options_(options), edges_(grid, options) {
  sync_bounds();
}

template <class Q>
void DStarLiteT<Q>::sync_bounds() {
  const CellBox nb = grid_.bounds();
  if (nb == bounds_) return;
  const CellBox old = bounds_;
  const size_t n = nb.count();
  std::vector<double> g(n, kInf), rhs(n, kInf);
  std::vector<uint32_t> stamp(n, 0u);
  auto new_id = [&](size_t old_id) {
    const size_t nx = size_t(old.size[0]), ny = size_t(old.size[1]);
    const Index3 c{int(old_id % nx) + old.lo.x, int((old_id / nx) % ny) + old.lo.y, int(old_id / (nx * ny)) + old.lo.z};
    return uint32_t(grid_.id(c));
  };
  // Row by row: the grid never shrinks, so each old x row is one contiguous run of the new
  // arrays (no per-cell id -> coords division on a grid of millions of cells).
  for (int z = old.lo.z; z < old.lo.z + old.size[2]; ++z)
    for (int y = old.lo.y; y < old.lo.y + old.size[1]; ++y) {
      const size_t i0 = (size_t(z - old.lo.z) * size_t(old.size[1]) + size_t(y - old.lo.y)) * size_t(old.size[0]);
      const size_t j0 = grid_.id({old.lo.x, y, z});
      for (size_t x = 0; x < size_t(old.size[0]); ++x) {
        if (stamp_[i0 + x] != gen_) continue;
        g[j0 + x] = g_[i0 + x];
        rhs[j0 + x] = rhs_[i0 + x];
        stamp[j0 + x] = gen_;
      }
    }
  if (old.empty()) queue_.resize(n); else queue_.remap([&](uint32_t i) { return new_id(i); }, n);
  g_.swap(g);
  rhs_.swap(rhs);
  stamp_.swap(stamp);
  bounds_ = nb;
  edges_.sync();
  if (!has_goal_ || old.empty()) return;
  goal_id_ = grid_.id(goal_);
  // New cells next to the old box may now have a finite rhs through the old border cells: the
  // one-cell shell around the old box (rows inside it only have their two x ends on the shell).
  auto seed = [&](const Index3& c) {
    if (!nb.contains(c)) return;
    const size_t i = grid_.id(c);
    const double r = best_successor(i, c);
    if (r < kInf) {
      touch(i);
      rhs_[i] = r;
      update_vertex(i, c);
    }
  };
  const int xa = old.lo.x - 1, xb = old.lo.x + old.size[0];
  for (int z = old.lo.z - 1; z <= old.lo.z + old.size[2]; ++z)
    for (int y = old.lo.y - 1; y <= old.lo.y + old.size[1]; ++y) {
      const bool shell_row = z == old.lo.z - 1 || z == old.lo.z + old.size[2] || y == old.lo.y - 1 ||
                             y == old.lo.y + old.size[1];
      if (shell_row) {
        for (int x = xa; x <= xb; ++x) seed({x, y, z});
      } else {
        seed({xa, y, z});
        seed({xb, y, z});
      }
    }
}

template <class Q>
void DStarLiteT<Q>::set_goal(const Index3& goal) {
  sync_bounds();
  if (!inside(goal)) throw std::out_of_range("D* Lite goal outside the planning grid");
  if (++gen_ == 0) {
    std::fill(stamp_.begin(), stamp_.end(), 0u);
    gen_ = 1;
  }
  queue_.clear();
  k_m_ = 0.0;
  goal_ = goal;
  goal_id_ = grid_.id(goal);
  has_goal_ = true;
  last_start_ = start_;
  touch(goal_id_);
  rhs_[goal_id_] = 0.0;
  queue_.insert(uint32_t(goal_id_), calc_key(goal_id_, goal_));
}

template <class Q>
void DStarLiteT<Q>::set_start(const Index3& start) {
  if (has_start_ && has_goal_ && start != start_) {
    k_m_ += edges_.heuristic(last_start_, start);
  }
  last_start_ = start;
  start_ = start;
  has_start_ = true;
}

template <class Q>
Key DStarLiteT<Q>::calc_key(size_t i, const Index3& c) const {
  const double m = std::min(g_of(i), rhs_of(i));
  return {m + edges_.heuristic(start_, c) + k_m_, m};
}

template <class Q>
void DStarLiteT<Q>::update_vertex(size_t i, const Index3& c) {
  const bool in = queue_.contains(uint32_t(i));
  if (g_of(i) != rhs_of(i)) {
    const Key k = calc_key(i, c);
    if (in) queue_.update(uint32_t(i), k); else queue_.insert(uint32_t(i), k);
  } else if (in) {
    queue_.remove(uint32_t(i));
  }
}

template <class Q>
double DStarLiteT<Q>::best_successor(size_t i, const Index3& c, int* best_dir, double* best_edge) const {
  if (best_dir) *best_dir = -1;
  if (grid_.blocked(i)) return kInf;
  double best = kInf;
  for (int d = 0; d < EdgeModel::kDirs; ++d) {
    const Index3& o = edges_.dir(d);
    const Index3 v{c.x + o.x, c.y + o.y, c.z + o.z};
    if (!inside(v)) continue;
    const size_t vi = size_t(ptrdiff_t(i) + edges_.offset(d));
    const double gv = g_of(vi);
    if (gv == kInf) continue;
    const double e = edges_.cost(i, vi, d);
    if (e + gv < best) {
      best = e + gv;
      if (best_dir) { *best_dir = d; *best_edge = e; }
    }
  }
  return best;
}

template <class Q>
void DStarLiteT<Q>::update_cells(const std::vector<Index3>& changed) {
  sync_bounds();
  if (!has_goal_ || changed.empty()) return;
  // Deduplicate the 3x3x3 neighbourhoods with a generation mark (O(n), no sort).
  if (mark_.size() != grid_.num_cells()) { mark_.assign(grid_.num_cells(), 0u); mark_gen_ = 0; }
  if (++mark_gen_ == 0) { std::fill(mark_.begin(), mark_.end(), 0u); mark_gen_ = 1; }
  scratch_.clear();
  for (const Index3& c : changed)
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const Index3 n{c.x + dx, c.y + dy, c.z + dz};
          if (!inside(n)) continue;
          const size_t i = grid_.id(n);
          if (mark_[i] == mark_gen_) continue;
          mark_[i] = mark_gen_;
          scratch_.push_back(i);
        }
  for (size_t i : scratch_) {
    if (i == goal_id_) continue;
    if (grid_.blocked(i)) {
      // Every edge of a blocked cell costs +inf, so no rhs depends on its g: make it consistent
      // at infinity directly instead of queueing it (saves one expansion per newly blocked cell).
      if (stamp_[i] == gen_) { g_[i] = kInf; rhs_[i] = kInf; }
      if (queue_.contains(uint32_t(i))) queue_.remove(uint32_t(i));
      continue;
    }
    const Index3 c = grid_.coords(i);
    const double r = best_successor(i, c);
    if (r != rhs_of(i)) {
      touch(i);
      rhs_[i] = r;
    }
    update_vertex(i, c);
  }
}

template <class Q>
template <class Fn>
void DStarLiteT<Q>::for_each_predecessor(size_t u, const Index3& cu, Fn&& fn) {
  for (int d = 0; d < EdgeModel::kDirs; ++d) {
    const Index3& o = edges_.dir(d);
    const Index3 v{cu.x + o.x, cu.y + o.y, cu.z + o.z};
    if (!inside(v)) continue;
    const size_t vi = size_t(ptrdiff_t(u) + edges_.offset(d));
    if (vi == goal_id_) continue;
    const double e = edges_.cost(u, vi, d);  // symmetric: c(v, u) == c(u, v)
    if (e == kInf) continue;
    fn(vi, v, e);
  }
}

template <class Q>
size_t DStarLiteT<Q>::compute_shortest_path(size_t limit, bool* limit_hit) {
  size_t expansions = 0;
  const size_t s = grid_.id(start_);
  while (!queue_.empty()) {
    const Key top = queue_.top_key();
    const Key ks = calc_key(s, start_);
    if (!(top < ks) && !(rhs_of(s) > g_of(s))) break;
    if (expansions >= limit) {
      *limit_hit = true;
      break;
    }
    ++expansions;
    const uint32_t u = queue_.top();
    const Index3 cu = grid_.coords(u);
    const Key knew = calc_key(u, cu);
    if (top < knew) {
      queue_.update(u, knew);
      continue;
    }
    const double gu = g_[u], ru = rhs_[u];  // u is in the queue, so its state is live
    if (gu > ru) {
      g_[u] = ru;
      queue_.remove(u);
      for_each_predecessor(u, cu, [&](size_t vi, const Index3& v, double e) {
        const double nr = e + ru;
        if (nr < rhs_of(vi)) {
          touch(vi);
          rhs_[vi] = nr;
          update_vertex(vi, v);
        }
      });
    } else {
      const double g_old = gu;
      g_[u] = kInf;
      if (u != goal_id_) rhs_[u] = best_successor(u, cu);
      update_vertex(u, cu);
      for_each_predecessor(u, cu, [&](size_t vi, const Index3& v, double e) {
        if (rhs_of(vi) == e + g_old) {  // vi's rhs came through u: recompute it
          rhs_[vi] = best_successor(vi, v);
          update_vertex(vi, v);
        }
      });
    }
  }
  return expansions;
}

template <class Q>
SearchResult DStarLiteT<Q>::plan() {
  sync_bounds();
  if (!has_goal_ || !has_start_) throw std::logic_error("D* Lite plan() needs a goal and a start");
  if (!inside(start_)) throw std::out_of_range("D* Lite start outside the planning grid");
  SearchResult r;
  bool hit = false;
  r.expansions = compute_shortest_path(options_.max_expansions, &hit);
  if (hit) {
    r.status = SearchStatus::kExpansionLimit;
    return r;
  }
  const size_t s = grid_.id(start_);
  if (grid_.blocked(s) || grid_.blocked(goal_id_) || (s != goal_id_ && rhs_of(s) == kInf)) {
    r.status = SearchStatus::kUnreachable;
    return r;
  }
  size_t cur = s;
  Index3 c = start_;
  double total = 0.0;
  r.path.push_back(c);
  const size_t max_steps = grid_.num_cells();
  while (cur != goal_id_) {
    int best_d = -1;
    double best_e = kInf;
    best_successor(cur, c, &best_d, &best_e);  // the move minimising c + g (D* Lite main loop)
    if (best_d < 0 || r.path.size() > max_steps) {  // inconsistent state; never observed
      r.path.clear();
      r.status = SearchStatus::kUnreachable;
      return r;
    }
    total += best_e;
    cur = size_t(ptrdiff_t(cur) + edges_.offset(best_d));
    const Index3& o = edges_.dir(best_d);
    c = {c.x + o.x, c.y + o.y, c.z + o.z};
    r.path.push_back(c);
  }
  r.cost = total;
  r.status = SearchStatus::kFound;
  return r;
}

template <class Q>
size_t DStarLiteT<Q>::count_invariant_violations() {
  sync_bounds();
  size_t bad = 0;
  for (size_t i = 0; i < grid_.num_cells(); ++i) {
    const Index3 c = grid_.coords(i);
    const double r = i == goal_id_ ? 0.0 : best_successor(i, c);
    if (has_goal_ && r != rhs_of(i)) {
      ++bad;
    }
    if (queue_.contains(uint32_t(i)) != (g_of(i) != rhs_of(i))) ++bad;
  }
  return bad;
}

template <class Q>
double DStarLiteT<Q>::g(const Index3& c) const {
  return inside(c) && bounds_ == grid_.bounds() ? g_of(grid_.id(c)) : kInf;
}
template <class Q>
double DStarLiteT<Q>::rhs(const Index3& c) const {
  return inside(c) && bounds_ == grid_.bounds() ? rhs_of(grid_.id(c)) : kInf;
}

// ---------------------------------------------------------------------------------------------
// A*

template <class Q>
AStarT<Q>::AStarT(const PlanningGrid& grid, const SearchOptions& options)
    : grid_(grid), options_(options), edges_(grid, options) {}

template <class Q>
SearchResult AStarT<Q>::search(const Index3& start, const Index3& goal) {
  if (grid_.bounds() != bounds_) {
    bounds_ = grid_.bounds();
    const size_t n = bounds_.count();
    g_.assign(n, 0.0);
    stamp_.assign(n, 0u);
    closed_.assign(n, 0u);
    parent_.assign(n, 0);
    queue_.resize(n);
    edges_.sync();
    gen_ = 0;
  }
  if (!grid_.contains(start) || !grid_.contains(goal)) throw std::out_of_range("A* start/goal outside the grid");
  if (++gen_ == 0) {
    std::fill(stamp_.begin(), stamp_.end(), 0u);
    std::fill(closed_.begin(), closed_.end(), 0u);
    gen_ = 1;
  }
  queue_.clear();
  SearchResult r;
  const size_t s = grid_.id(start), t = grid_.id(goal);
  if (grid_.blocked(s) || grid_.blocked(t)) return r;  // unreachable
  stamp_[s] = gen_;
  g_[s] = 0.0;
  queue_.insert(uint32_t(s), {edges_.heuristic(start, goal), -0.0});
  bool found = false;
  while (!queue_.empty()) {
    const uint32_t u = queue_.top();
    queue_.pop();
    if (u == t) { found = true; break; }
    if (r.expansions >= options_.max_expansions) {
      r.status = SearchStatus::kExpansionLimit;
      return r;
    }
    ++r.expansions;
    closed_[u] = gen_;
    const Index3 cu = grid_.coords(u);
    const double gu = g_[u];
    for (int d = 0; d < EdgeModel::kDirs; ++d) {
      const Index3& o = edges_.dir(d);
      const Index3 v{cu.x + o.x, cu.y + o.y, cu.z + o.z};
      if (!grid_.contains(v)) continue;
      const size_t vi = size_t(ptrdiff_t(u) + edges_.offset(d));
      const double e = edges_.cost(u, vi, d);
      if (e == std::numeric_limits<double>::infinity()) continue;
      const double ng = gu + e;
      const Key k{ng + edges_.heuristic(v, goal), -ng};
      if (stamp_[vi] != gen_) {
        stamp_[vi] = gen_;
        g_[vi] = ng;
        parent_[vi] = uint8_t(d);
        queue_.insert(uint32_t(vi), k);
      } else if (ng < g_[vi]) {
        g_[vi] = ng;
        parent_[vi] = uint8_t(d);
        if (queue_.contains(uint32_t(vi))) queue_.update(uint32_t(vi), k);
        else { closed_[vi] = 0; queue_.insert(uint32_t(vi), k); }  // reopened (rounding only)
      }
    }
  }
  if (!found) {
    r.status = SearchStatus::kUnreachable;
    return r;
  }
  r.status = SearchStatus::kFound;
  r.cost = g_[t];
  for (Index3 c = goal;;) {
    r.path.push_back(c);
    if (c == start) break;
    const Index3& o = edges_.dir(parent_[grid_.id(c)]);
    c = {c.x - o.x, c.y - o.y, c.z - o.z};
  }
  std::reverse(r.path.begin(), r.path.end());
  return r;
}

template class DStarLiteT<IndexedBinaryHeap>;
template class DStarLiteT<LazyHeap>;
template class AStarT<IndexedBinaryHeap>;
template class AStarT<LazyHeap>;

}  // namespace kestrel::planning
