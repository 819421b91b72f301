#include "kestrel/dstar_planner/grid.h"

#include <octomap/OcTree.h>

#include <algorithm>
#include <stdexcept>
#include <string>

#include "kestrel/common/error.h"

namespace kestrel::planning {
namespace {

int floor_div_scaled(double v) { return int(std::floor(v)); }

size_t box_id(const CellBox& b, const Index3& c) {
  return (size_t(c.z - b.lo.z) * size_t(b.size[1]) + size_t(c.y - b.lo.y)) * size_t(b.size[0]) +
         size_t(c.x - b.lo.x);
}

CellBox intersect(const CellBox& a, const CellBox& b) {
  CellBox r;
  const int alo[3] = {a.lo.x, a.lo.y, a.lo.z}, blo[3] = {b.lo.x, b.lo.y, b.lo.z};
  int lo[3];
  for (int k = 0; k < 3; ++k) {
    lo[k] = std::max(alo[k], blo[k]);
    r.size[k] = std::min(alo[k] + a.size[k], blo[k] + b.size[k]) - lo[k];
  }
  r.lo = {lo[0], lo[1], lo[2]};
  return r;
}

// Copies the values of `old_box` that lie inside `new_box` (row by row).
template <typename T>
void copy_overlap(const std::vector<T>& src, const CellBox& old_box, std::vector<T>* dst, const CellBox& new_box) {
  if (old_box.empty()) return;
  const CellBox ov = intersect(old_box, new_box);
  if (ov.empty()) return;
  for (int z = ov.lo.z; z < ov.lo.z + ov.size[2]; ++z) {
    for (int y = ov.lo.y; y < ov.lo.y + ov.size[1]; ++y) {
      const Index3 c{ov.lo.x, y, z};
      std::copy_n(src.begin() + box_id(old_box, c), ov.size[0], dst->begin() + box_id(new_box, c));
    }
  }
}

void validate(const GridOptions& o) {
  auto bad = [](const std::string& field, const std::string& msg) {
    throw InputError("planner options", field, msg);
  };
  if (!(o.map_resolution > 0) || !std::isfinite(o.map_resolution)) bad("map_resolution", "must be > 0");
  if (!(o.resolution > 0) || !std::isfinite(o.resolution)) bad("resolution", "must be > 0");
  if (o.resolution < o.map_resolution * (1 - 1e-9))
    bad("resolution", "planning resolution must be >= map resolution");
  if (!(o.safety_radius >= 0) || !std::isfinite(o.safety_radius)) bad("safety_radius", "must be >= 0");
  if (o.safety_radius / o.resolution > 60) bad("safety_radius", "more than 60 cells; raise the resolution");
  if (!(o.occupied_threshold >= 0 && o.occupied_threshold < 1)) bad("occupied_threshold", "must be in [0,1)");
  if (!(o.unknown_cost >= 0 && o.unknown_cost <= 1)) bad("unknown_cost", "must be in [0,1]");
  if (o.grow_margin_cells < 0) bad("grow_margin_cells", "must be >= 0");
  if (!(o.obstacle_hold_s >= 0) || !std::isfinite(o.obstacle_hold_s)) bad("obstacle_hold_s", "must be finite and >= 0");
}

}  // namespace

PlanningGrid::PlanningGrid(const GridOptions& options) : options_(options) {
  validate(options_);
  ratio_ = options_.resolution / options_.map_resolution;
  aggregating_ = ratio_ > 1 + 1e-9;
  const double rc = options_.safety_radius / options_.resolution;
  const int r = int(std::floor(rc + 1e-9));
  const long r2 = long(std::floor(rc * rc + 1e-9));
  for (int z = -r; z <= r; ++z)
    for (int y = -r; y <= r; ++y)
      for (int x = -r; x <= r; ++x)
        if (long(x) * x + long(y) * y + long(z) * z <= r2) sphere_.push_back({x, y, z});
  std::stable_sort(sphere_.begin(), sphere_.end(), [](const Index3& a, const Index3& b) {
    return a.x * a.x + a.y * a.y + a.z * a.z < b.x * b.x + b.y * b.y + b.z * b.z;
  });
}

Index3 PlanningGrid::cell_of(const Eigen::Vector3d& p) const {
  const double s = 1.0 / options_.resolution;
  return {floor_div_scaled(p.x() * s), floor_div_scaled(p.y() * s), floor_div_scaled(p.z() * s)};
}

Index3 PlanningGrid::planning_cell_of_map(const Index3& m) const {
  if (!aggregating_) return m;
  // A map-cell centre exactly on a planning-cell face (e.g. 0.08 m cells in 0.2 m cells) belongs
  // to the upper cell; the epsilon makes that independent of rounding.
  const double s = options_.map_resolution / options_.resolution;
  return {floor_div_scaled((m.x + 0.5) * s + 1e-7), floor_div_scaled((m.y + 0.5) * s + 1e-7),
          floor_div_scaled((m.z + 0.5) * s + 1e-7)};
}

CellBox PlanningGrid::map_box_for(const CellBox& b) const {
  CellBox m;
  const int lo[3] = {b.lo.x, b.lo.y, b.lo.z};
  int mlo[3];
  for (int k = 0; k < 3; ++k) {
    mlo[k] = int(std::floor(lo[k] * ratio_)) - 1;
    m.size[k] = int(std::ceil((lo[k] + b.size[k]) * ratio_)) + 1 - mlo[k];
  }
  m.lo = {mlo[0], mlo[1], mlo[2]};
  return m;
}

bool PlanningGrid::grow_to_include(const Index3& c, int margin_cells, std::vector<Index3>* changed) {
  CellBox b;
  b.lo = {c.x - margin_cells, c.y - margin_cells, c.z - margin_cells};
  b.size = {2 * margin_cells + 1, 2 * margin_cells + 1, 2 * margin_cells + 1};
  return grow_to_include(b, changed);
}

bool PlanningGrid::grow_to_include(const CellBox& box, std::vector<Index3>* changed) {
  if (box.empty()) return false;
  const int m = options_.grow_margin_cells;
  const int blo[3] = {box.lo.x, box.lo.y, box.lo.z};
  CellBox nb;
  if (bounds_.empty()) {
    nb.lo = {blo[0] - m, blo[1] - m, blo[2] - m};
    for (int k = 0; k < 3; ++k) nb.size[k] = box.size[k] + 2 * m;
  } else {
    const int olo[3] = {bounds_.lo.x, bounds_.lo.y, bounds_.lo.z};
    bool grow = false;
    int nlo[3], nhi[3];
    for (int k = 0; k < 3; ++k) {
      const int ohi = olo[k] + bounds_.size[k];
      const int extra = std::max(m, bounds_.size[k] / 4);  // geometric growth amortises re-indexing
      nlo[k] = olo[k];
      nhi[k] = ohi;
      if (blo[k] < olo[k]) { nlo[k] = blo[k] - extra; grow = true; }
      if (blo[k] + box.size[k] > ohi) { nhi[k] = blo[k] + box.size[k] + extra; grow = true; }
    }
    if (!grow) return false;
    nb.lo = {nlo[0], nlo[1], nlo[2]};
    for (int k = 0; k < 3; ++k) nb.size[k] = nhi[k] - nlo[k];
  }
  if (double(nb.size[0]) * nb.size[1] * nb.size[2] > 4.0e8)
    throw InputError("planning grid", "bounds", "grid would exceed 4e8 cells; check coordinates/resolution");
  pending_changed_ = changed;
  reallocate(nb);
  pending_changed_ = nullptr;
  return true;
}

void PlanningGrid::reallocate(const CellBox& nb) {
  const CellBox old = bounds_;
  const float unknown = float(options_.unknown_cost);
  std::vector<float> cost(nb.count(), unknown);
  std::vector<uint32_t> near(nb.count(), 0u);
  copy_overlap(cost_, old, &cost, nb);
  copy_overlap(near_, old, &near, nb);
  if (aggregating_) {
    MapLayer layer;
    layer.box = map_box_for(nb);
    layer.cost.assign(layer.box.count(), std::numeric_limits<float>::quiet_NaN());
    copy_overlap(layer_.cost, layer_.box, &layer.cost, layer.box);
    layer_ = std::move(layer);
  }
  cost_.swap(cost);
  near_.swap(near);
  bounds_ = nb;
  ++generation_;
  // Occupied cells of the old box spill their inflation into the new cells. Only cells within
  // the sphere radius of a face that actually moved can reach a new cell (on a face that stayed,
  // everything beyond it is outside the new box too). Visiting just those slabs keeps a growth in
  // one direction from rescanning, e.g., a whole ground slab lying along another face.
  if (!old.empty()) {
    int rc = 0;
    for (const Index3& o : sphere_) rc = std::max(rc, std::abs(o.x));
    const int olo[3] = {old.lo.x, old.lo.y, old.lo.z}, nlo[3] = {nb.lo.x, nb.lo.y, nb.lo.z};
    bool grown_lo[3], grown_hi[3];
    for (int k = 0; k < 3; ++k) {
      grown_lo[k] = nlo[k] < olo[k];
      grown_hi[k] = nlo[k] + nb.size[k] > olo[k] + old.size[k];
    }
    auto near_grown = [&](int k, int v) {
      return (grown_lo[k] && v - olo[k] <= rc) || (grown_hi[k] && olo[k] + old.size[k] - 1 - v <= rc);
    };
    auto spill = [&](int x, int y, int z) {
      if (!occupied(id({x, y, z}))) return;
      for (const Index3& o : sphere_) {
        const Index3 t{x + o.x, y + o.y, z + o.z};
        if (bounds_.contains(t) && !old.contains(t)) ++near_[id(t)];
      }
    };
    const int x0 = old.lo.x, x1 = old.lo.x + old.size[0];  // [x0, x1)
    // x sub-ranges next to grown x faces, merged so no cell is visited twice.
    const int lo_end = grown_lo[0] ? std::min(x1, x0 + rc + 1) : x0;
    const int hi_begin = grown_hi[0] ? std::max(lo_end, x1 - rc - 1) : x1;
    for (int z = old.lo.z; z < old.lo.z + old.size[2]; ++z)
      for (int y = old.lo.y; y < old.lo.y + old.size[1]; ++y) {
        if (near_grown(2, z) || near_grown(1, y)) {
          for (int x = x0; x < x1; ++x) spill(x, y, z);
          continue;
        }
        for (int x = x0; x < lo_end; ++x) spill(x, y, z);
        for (int x = hi_begin; x < x1; ++x) spill(x, y, z);
      }
  }
  // New cells that are occupied by default (unknown_cost above the threshold) inflate everything.
  if (unknown > options_.occupied_threshold) {
    for (int z = nb.lo.z; z < nb.lo.z + nb.size[2]; ++z)
      for (int y = nb.lo.y; y < nb.lo.y + nb.size[1]; ++y)
        for (int x = nb.lo.x; x < nb.lo.x + nb.size[0]; ++x) {
          const Index3 c{x, y, z};
          if (!old.contains(c)) inflate(c, +1, pending_changed_);
        }
  }
}

void PlanningGrid::inflate(const Index3& c, int delta, std::vector<Index3>* changed) {
  for (const Index3& o : sphere_) {
    const Index3 t{c.x + o.x, c.y + o.y, c.z + o.z};
    if (!bounds_.contains(t)) continue;
    uint32_t& n = near_[id(t)];
    const bool was = n != 0;
    n = uint32_t(int64_t(n) + delta);
    if (changed && was != (n != 0)) changed->push_back(t);
  }
}

void PlanningGrid::set_effective(const Index3& p, float eff, std::vector<Index3>* changed) {
  const size_t i = id(p);
  const bool now_occ = eff > options_.occupied_threshold;
  if (!held_.empty()) {
    auto h = held_.find(pack(p));
    if (h != held_.end()) {
      if (!now_occ) {  // still free in the map: stays held, released with the newest map value
        h->second.cost = eff;
        return;
      }
      held_.erase(h);  // occupied again: the map's value applies, the hold ends (and restarts later)
    }
  }
  if (holding_ && options_.obstacle_hold_s > 0 && !now_occ && cost_[i] > options_.occupied_threshold) {
    const double until = map_time_s_ + options_.obstacle_hold_s;
    held_[pack(p)] = {until, eff, p};
    releases_.push({until, pack(p)});
    return;
  }
  set_cost(i, p, eff, changed);
}

void PlanningGrid::release_held(std::vector<Index3>* changed) {
  while (!releases_.empty() && releases_.top().first <= map_time_s_) {
    const auto [until, key] = releases_.top();
    releases_.pop();
    auto h = held_.find(key);
    if (h == held_.end() || h->second.until_s != until) continue;  // renewed or ended since
    const Hold hold = h->second;
    held_.erase(h);
    set_cost(id(hold.cell), hold.cell, hold.cost, changed);
  }
}

void PlanningGrid::set_cost(size_t i, const Index3& p, float eff, std::vector<Index3>* changed) {
  const float old = cost_[i];
  if (old == eff) return;
  const bool was_occ = old > options_.occupied_threshold;
  const bool now_occ = eff > options_.occupied_threshold;
  cost_[i] = eff;
  if (changed) changed->push_back(p);
  if (was_occ != now_occ) inflate(p, now_occ ? +1 : -1, changed);
}

float PlanningGrid::aggregate(const Index3& p) const {
  const int pc[3] = {p.x, p.y, p.z};
  int lo[3], hi[3];
  const double s = options_.map_resolution / options_.resolution;
  for (int k = 0; k < 3; ++k) {
    lo[k] = int(std::floor(pc[k] * ratio_)) - 1;
    hi[k] = int(std::ceil((pc[k] + 1) * ratio_)) + 1;
    while (floor_div_scaled((lo[k] + 0.5) * s + 1e-7) < pc[k]) ++lo[k];
    while (floor_div_scaled((hi[k] - 0.5) * s + 1e-7) > pc[k]) --hi[k];
  }
  bool known = false;
  float best = 0.f;
  for (int z = lo[2]; z < hi[2]; ++z)
    for (int y = lo[1]; y < hi[1]; ++y)
      for (int x = lo[0]; x < hi[0]; ++x) {
        const float v = layer_.cost[box_id(layer_.box, {x, y, z})];
        if (std::isnan(v)) continue;
        best = known ? std::max(best, v) : v;
        known = true;
      }
  return known ? best : float(options_.unknown_cost);
}

void PlanningGrid::apply_changes(const std::vector<CellChange>& changes, std::vector<Index3>* changed,
                                 double stamp_s) {
  holding_ = std::isfinite(stamp_s);
  if (holding_) {
    map_time_s_ = std::max(map_time_s_, stamp_s);
    release_held(changed);
  }
  if (changes.empty()) return;
  Index3 lo = planning_cell_of_map(changes.front().map_index), hi = lo;
  for (size_t i = 0; i < changes.size(); ++i) {
    const float c = changes[i].cost;
    if (!std::isfinite(c) || c > 1.f || (c < 0.f && c != kUnknownCost))
      throw InputError("cell changes", "cost",
                       "change " + std::to_string(i) + " at map cell (" + std::to_string(changes[i].map_index.x) +
                           "," + std::to_string(changes[i].map_index.y) + "," +
                           std::to_string(changes[i].map_index.z) + ") has cost " + std::to_string(c) +
                           " (expected [0,1] or kUnknownCost)");
    const Index3 p = planning_cell_of_map(changes[i].map_index);
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  grow_to_include(CellBox{lo, {hi.x - lo.x + 1, hi.y - lo.y + 1, hi.z - lo.z + 1}}, changed);
  const float unknown = float(options_.unknown_cost);
  if (!aggregating_) {
    for (const CellChange& ch : changes)
      set_effective(ch.map_index, ch.cost == kUnknownCost ? unknown : ch.cost, changed);
    return;
  }
  std::vector<size_t> touched;
  touched.reserve(changes.size());
  for (const CellChange& ch : changes) {
    layer_.cost[box_id(layer_.box, ch.map_index)] =
        ch.cost == kUnknownCost ? std::numeric_limits<float>::quiet_NaN() : ch.cost;
    touched.push_back(id(planning_cell_of_map(ch.map_index)));
  }
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  for (size_t t : touched) {
    const Index3 p = coords(t);
    set_effective(p, aggregate(p), changed);
  }
}

void PlanningGrid::set_planning_costs(const std::vector<std::pair<Index3, float>>& cells,
                                      std::vector<Index3>* changed) {
  if (aggregating_)
    throw std::logic_error("set_planning_costs needs map_resolution == resolution");
  std::vector<CellChange> ch;
  ch.reserve(cells.size());
  for (const auto& [c, v] : cells) ch.push_back({c, v});
  apply_changes(ch, changed);
}

void PlanningGrid::load_octree(const octomap::OcTree& tree, std::vector<Index3>* changed) {
  if (std::abs(tree.getResolution() - options_.map_resolution) > 1e-9 * options_.map_resolution)
    throw InputError("octree", "resolution",
                     "tree resolution " + std::to_string(tree.getResolution()) + " != map_resolution " +
                         std::to_string(options_.map_resolution));
  std::vector<CellChange> changes;
  const double res = tree.getResolution();
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const double size = it.getSize();
    const int n = int(std::lround(size / res));
    const double occ = it->getOccupancy();
    if (!std::isfinite(occ)) throw InputError("octree", "occupancy", "non-finite log-odds in a leaf");
    const Index3 lo{int(std::lround((it.getX() - size / 2) / res)), int(std::lround((it.getY() - size / 2) / res)),
                    int(std::lround((it.getZ() - size / 2) / res))};
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) changes.push_back({{lo.x + x, lo.y + y, lo.z + z}, float(occ)});
  }
  apply_changes(changes, changed);
}

std::vector<uint32_t> PlanningGrid::inflation_from_scratch() const {
  std::vector<uint32_t> near(num_cells(), 0u);
  for (size_t i = 0; i < num_cells(); ++i) {
    if (!occupied(i)) continue;
    const Index3 c = coords(i);
    for (const Index3& o : sphere_) {
      const Index3 t{c.x + o.x, c.y + o.y, c.z + o.z};
      if (bounds_.contains(t)) ++near[id(t)];
    }
  }
  return near;
}

}  // namespace kestrel::planning
