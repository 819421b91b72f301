#include "kestrel/dstar_planner/smoothing.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace kestrel::planning {

bool point_clear(const PlanningGrid& grid, const Eigen::Vector3d& p) {
  const Index3 c = grid.cell_of(p);
  return grid.contains(c) && !grid.blocked(grid.id(c));
}

bool segment_clear(const PlanningGrid& grid, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  // Amanatides & Woo traversal; when the segment crosses an edge or a corner exactly, the cells
  // sharing it are visited one axis at a time, which is conservative.
  const double res = grid.resolution();
  Index3 c = grid.cell_of(a);
  const Index3 end = grid.cell_of(b);
  const Eigen::Vector3d d = b - a;
  int cur[3] = {c.x, c.y, c.z};
  const int last[3] = {end.x, end.y, end.z};
  int step[3];
  double t_max[3], t_delta[3];
  for (int k = 0; k < 3; ++k) {
    if (d[k] > 0) {
      step[k] = 1;
      t_max[k] = ((cur[k] + 1) * res - a[k]) / d[k];
      t_delta[k] = res / d[k];
    } else if (d[k] < 0) {
      step[k] = -1;
      t_max[k] = (cur[k] * res - a[k]) / d[k];
      t_delta[k] = -res / d[k];
    } else {
      step[k] = 0;
      t_max[k] = std::numeric_limits<double>::infinity();
      t_delta[k] = std::numeric_limits<double>::infinity();
    }
  }
  const int max_steps = std::abs(last[0] - cur[0]) + std::abs(last[1] - cur[1]) + std::abs(last[2] - cur[2]) + 3;
  for (int n = 0; n <= max_steps; ++n) {
    const Index3 cell{cur[0], cur[1], cur[2]};
    if (!grid.contains(cell) || grid.blocked(grid.id(cell))) return false;
    if (cur[0] == last[0] && cur[1] == last[1] && cur[2] == last[2]) return true;
    int k = 0;
    if (t_max[1] < t_max[k]) k = 1;
    if (t_max[2] < t_max[k]) k = 2;
    if (t_max[k] > 1.0 + 1e-12) return true;  // rounding: the end cell was reached by position
    cur[k] += step[k];
    t_max[k] += t_delta[k];
  }
  return true;
}

std::vector<Eigen::Vector3d> prune_path(const PlanningGrid& grid, const std::vector<Eigen::Vector3d>& points) {
  if (points.size() <= 2) return points;
  std::vector<Eigen::Vector3d> out{points.front()};
  size_t i = 0;
  while (i + 1 < points.size()) {
    size_t j = i + 1;  // the next grid cell is always reachable (it is an edge of the grid path)
    while (j + 1 < points.size() && segment_clear(grid, points[i], points[j + 1])) ++j;
    out.push_back(points[j]);
    i = j;
  }
  return out;
}

Eigen::Vector3d catmull_rom(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                            const Eigen::Vector3d& p3, double u) {
  // Centripetal parameterisation (alpha = 1/2), Barry-Goldman pyramid.
  auto knot = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::max(std::sqrt((b - a).norm()), 1e-9);
  };
  const double t0 = 0, t1 = t0 + knot(p0, p1), t2 = t1 + knot(p1, p2), t3 = t2 + knot(p2, p3);
  const double t = t1 + u * (t2 - t1);
  const Eigen::Vector3d a1 = ((t1 - t) * p0 + (t - t0) * p1) / (t1 - t0);
  const Eigen::Vector3d a2 = ((t2 - t) * p1 + (t - t1) * p2) / (t2 - t1);
  const Eigen::Vector3d a3 = ((t3 - t) * p2 + (t - t2) * p3) / (t3 - t2);
  const Eigen::Vector3d b1 = ((t2 - t) * a1 + (t - t0) * a2) / (t2 - t0);
  const Eigen::Vector3d b2 = ((t3 - t) * a2 + (t - t1) * a3) / (t3 - t1);
  return ((t2 - t) * b1 + (t - t1) * b2) / (t2 - t1);
}

double polyline_length(const std::vector<Eigen::Vector3d>& points) {
  double len = 0;
  for (size_t i = 1; i < points.size(); ++i) len += (points[i] - points[i - 1]).norm();
  return len;
}

SmoothedPath smooth_path(const PlanningGrid& grid, const std::vector<Index3>& cells, const SmoothingOptions& options) {
  SmoothedPath out;
  for (const Index3& c : cells) out.raw.push_back(grid.center(c));
  if (out.raw.empty()) return out;
  out.pruned = options.prune ? prune_path(grid, out.raw) : out.raw;
  const auto& w = out.pruned;
  out.smoothed.push_back(w.front());
  const double spacing = std::max(options.sample_spacing, 1e-3);
  for (size_t i = 0; i + 1 < w.size(); ++i) {
    const double len = (w[i + 1] - w[i]).norm();
    const int n = std::max(1, int(std::ceil(len / spacing)));
    std::vector<Eigen::Vector3d> piece;
    piece.reserve(size_t(n));
    bool ok = options.spline && w.size() > 2;
    if (ok) {
      const Eigen::Vector3d p0 = i > 0 ? w[i - 1] : Eigen::Vector3d(2 * w[0] - w[1]);
      const Eigen::Vector3d p3 = i + 2 < w.size() ? w[i + 2] : Eigen::Vector3d(2 * w[i + 1] - w[i]);
      Eigen::Vector3d prev = w[i];
      for (int k = 1; k <= n; ++k) {
        const Eigen::Vector3d p = k == n ? w[i + 1] : catmull_rom(p0, w[i], w[i + 1], p3, double(k) / n);
        if (!segment_clear(grid, prev, p)) { ok = false; break; }
        piece.push_back(p);
        prev = p;
      }
    }
    if (ok) {
      ++out.spline_segments;
    } else {
      if (options.spline && w.size() > 2) ++out.fallback_segments;
      piece.clear();
      for (int k = 1; k <= n; ++k) piece.push_back(w[i] + (w[i + 1] - w[i]) * (double(k) / n));
    }
    out.smoothed.insert(out.smoothed.end(), piece.begin(), piece.end());
  }
  return out;
}

}  // namespace kestrel::planning
