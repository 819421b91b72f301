#include "kestrel/dstar_planner/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "kestrel/common/error.h"

namespace kestrel::planning {

const char* to_string(PlanStatus s) {
  switch (s) {
    case PlanStatus::kPathValid: return "path_valid";
    case PlanStatus::kGoalUnreachable: return "goal_unreachable";
    case PlanStatus::kGoalInObstacle: return "goal_in_obstacle";
    case PlanStatus::kStartInObstacle: return "start_in_obstacle";
    case PlanStatus::kNoGoal: return "no_goal";
    case PlanStatus::kNoStart: return "no_start";
    case PlanStatus::kExpansionLimit: return "expansion_limit";
  }
  return "?";
}

namespace {

// Runtime choice of the queue behind one interface.
struct Search {
  virtual ~Search() = default;
  virtual void set_goal(const Index3& g) = 0;
  virtual bool has_goal() const = 0;
  virtual Index3 goal() const = 0;
  virtual void set_start(const Index3& s) = 0;
  virtual void update_cells(const std::vector<Index3>& changed) = 0;
  virtual SearchResult plan() = 0;
  virtual const char* name() const = 0;
};

template <class Q>
struct SearchImpl : Search {
  SearchImpl(const PlanningGrid& grid, const SearchOptions& o) : d(grid, o) {}
  void set_goal(const Index3& g) override { d.set_goal(g); }
  bool has_goal() const override { return d.has_goal(); }
  Index3 goal() const override { return d.goal(); }
  void set_start(const Index3& s) override { d.set_start(s); }
  void update_cells(const std::vector<Index3>& changed) override { d.update_cells(changed); }
  SearchResult plan() override { return d.plan(); }
  const char* name() const override { return DStarLiteT<Q>::queue_name(); }
  DStarLiteT<Q> d;
};

void check_finite(const Eigen::Vector3d& p, const char* field) {
  if (!p.allFinite()) throw InputError("planner", field, "position is not finite");
}

}  // namespace

struct Planner::Impl {
  explicit Impl(const PlannerOptions& o) : grid(o.grid) {
    if (o.queue == QueueKind::kLazyHeap) search = std::make_unique<SearchImpl<LazyHeap>>(grid, o.search);
    else search = std::make_unique<SearchImpl<IndexedBinaryHeap>>(grid, o.search);
  }
  PlanningGrid grid;
  std::unique_ptr<Search> search;
  std::optional<Eigen::Vector3d> goal, start;
  std::vector<Index3> changed;
  std::vector<Index3> snap_offsets;
};

Planner::Planner(const PlannerOptions& options) : options_(options), impl_(std::make_unique<Impl>(options)) {
  if (!(options.snap_radius >= 0) || !std::isfinite(options.snap_radius))
    throw InputError("planner options", "snap_radius", "must be finite and >= 0");
  if (!(options.domain_margin >= 0) || !std::isfinite(options.domain_margin))
    throw InputError("planner options", "domain_margin", "must be finite and >= 0");
  const double rc = options.snap_radius / options.grid.resolution;
  const int r = int(std::floor(rc));
  for (int z = -r; z <= r; ++z)
    for (int y = -r; y <= r; ++y)
      for (int x = -r; x <= r; ++x)
        if (x * x + y * y + z * z <= rc * rc + 1e-9) impl_->snap_offsets.push_back({x, y, z});
  std::stable_sort(impl_->snap_offsets.begin(), impl_->snap_offsets.end(), [](const Index3& a, const Index3& b) {
    return a.x * a.x + a.y * a.y + a.z * a.z < b.x * b.x + b.y * b.y + b.z * b.z;
  });
}

Planner::~Planner() = default;

const PlanningGrid& Planner::grid() const { return impl_->grid; }
const char* Planner::queue_name() const { return impl_->search->name(); }

void Planner::cover(const Eigen::Vector3d& p) {
  impl_->changed.clear();
  const int margin = int(std::ceil(options_.domain_margin / options_.grid.resolution));
  impl_->grid.grow_to_include(impl_->grid.cell_of(p), margin, &impl_->changed);
  impl_->search->update_cells(impl_->changed);
}

void Planner::set_goal(const Eigen::Vector3d& goal_map) {
  check_finite(goal_map, "goal");
  impl_->goal = goal_map;
  cover(goal_map);
}

void Planner::clear_goal() { impl_->goal.reset(); }

void Planner::update_start(const Eigen::Vector3d& position_map) {
  check_finite(position_map, "start");
  impl_->start = position_map;
  cover(position_map);
}

void Planner::reserve(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  check_finite(lo, "reserve.lo");
  check_finite(hi, "reserve.hi");
  if ((hi.array() < lo.array()).any()) throw InputError("planner", "reserve", "hi is below lo on some axis");
  const Index3 a = impl_->grid.cell_of(lo), b = impl_->grid.cell_of(hi);
  impl_->changed.clear();
  impl_->grid.grow_to_include(CellBox{a, {b.x - a.x + 1, b.y - a.y + 1, b.z - a.z + 1}}, &impl_->changed);
  impl_->search->update_cells(impl_->changed);
}

void Planner::apply_changes(const std::vector<CellChange>& changes, double stamp_s) {
  impl_->changed.clear();
  impl_->grid.apply_changes(changes, &impl_->changed, stamp_s);
  impl_->search->update_cells(impl_->changed);
}

void Planner::load_octree(const octomap::OcTree& tree) {
  impl_->changed.clear();
  impl_->grid.load_octree(tree, &impl_->changed);
  impl_->search->update_cells(impl_->changed);
}

bool Planner::snap(const Index3& c, Index3* out) const {
  const PlanningGrid& g = impl_->grid;
  for (const Index3& o : impl_->snap_offsets) {
    const Index3 t{c.x + o.x, c.y + o.y, c.z + o.z};
    if (g.contains(t) && !g.blocked(g.id(t))) {
      *out = t;
      return true;
    }
  }
  return false;
}

PlanResult Planner::plan() {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  PlanResult r;
  auto finish = [&](PlanResult& res) -> PlanResult {
    res.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    return res;
  };
  if (!impl_->goal) { r.status = PlanStatus::kNoGoal; return finish(r); }
  if (!impl_->start) { r.status = PlanStatus::kNoStart; return finish(r); }
  PlanningGrid& g = impl_->grid;
  const Index3 goal_cell = g.cell_of(*impl_->goal), start_cell = g.cell_of(*impl_->start);
  Index3 goal_used = goal_cell, start_used = start_cell;
  bool goal_snapped = false, start_snapped = false;
  if (g.blocked(g.id(goal_cell))) {
    r.status = PlanStatus::kGoalInObstacle;
    if (!snap(goal_cell, &goal_used)) return finish(r);
    goal_snapped = true;
  }
  if (g.blocked(g.id(start_cell))) {
    if (!goal_snapped) r.status = PlanStatus::kStartInObstacle;
    if (!snap(start_cell, &start_used)) return finish(r);
    start_snapped = true;
  }
  r.fallback_used = goal_snapped || start_snapped;
  r.goal_used = g.center(goal_used);
  r.start_used = g.center(start_used);
  Search& s = *impl_->search;
  if (!s.has_goal() || s.goal() != goal_used) s.set_goal(goal_used);
  s.set_start(start_used);
  const auto ts = Clock::now();
  SearchResult sr = s.plan();
  r.search_ms = std::chrono::duration<double, std::milli>(Clock::now() - ts).count();
  r.expansions = sr.expansions;
  if (sr.status == SearchStatus::kExpansionLimit) { r.status = PlanStatus::kExpansionLimit; return finish(r); }
  if (sr.status == SearchStatus::kUnreachable) { r.status = PlanStatus::kGoalUnreachable; return finish(r); }
  if (!r.fallback_used) r.status = PlanStatus::kPathValid;
  r.cost = sr.cost;
  SmoothedPath sp = smooth_path(g, sr.path, options_.smoothing);
  r.raw_path = std::move(sp.raw);
  r.pruned_path = std::move(sp.pruned);
  r.smoothed_path = std::move(sp.smoothed);
  r.smoothing_fallback_segments = sp.fallback_segments;
  r.raw_length_m = polyline_length(r.raw_path);
  r.length_m = polyline_length(r.smoothed_path);
  return finish(r);
}

}  // namespace kestrel::planning
