// Brute-force references shared by the planner tests.
#pragma once

#include <cmath>
#include <vector>

#include "kestrel/dstar_planner/grid.h"

namespace kestrel::planning::testing {

/// True when some occupied cell centre lies within the safety radius of cell c (O(N)).
inline bool brute_force_blocked(const PlanningGrid& g, const Index3& c) {
  const double r = g.options().safety_radius / g.resolution();
  for (size_t i = 0; i < g.num_cells(); ++i) {
    if (!g.occupied(i)) continue;
    const Index3 o = g.coords(i);
    const double d2 = double(o.x - c.x) * (o.x - c.x) + double(o.y - c.y) * (o.y - c.y) +
                      double(o.z - c.z) * (o.z - c.z);
    if (d2 <= r * r + 1e-9) return true;
  }
  return false;
}

}  // namespace kestrel::planning::testing
