#include "kestrel/dstar_planner/octree_changes.h"

#include <cmath>
#include <string>

#include "kestrel/common/error.h"

namespace kestrel::planning {

float occupancy_cost(float log_odds) {
  return static_cast<float>(1.0 - 1.0 / (1.0 + std::exp(static_cast<double>(log_odds))));
}

void append_node_changes(uint16_t k0, uint16_t k1, uint16_t k2, int depth, float log_odds,
                         std::vector<CellChange>* out) {
  if (depth < kMinExpandDepth || depth > 16)
    throw InputError("octree node", "depth",
                     "depth " + std::to_string(depth) + " outside [" + std::to_string(kMinExpandDepth) + ", 16]");
  if (!std::isfinite(log_odds)) throw InputError("octree node", "log_odds", "not finite");
  const float c = occupancy_cost(log_odds);
  if (depth == 16) {
    out->push_back(CellChange::from_key(k0, k1, k2, c));
    return;
  }
  const int span = 1 << (16 - depth), half = span / 2;
  const int x0 = int(k0) - 32768 - half, y0 = int(k1) - 32768 - half, z0 = int(k2) - 32768 - half;
  out->reserve(out->size() + size_t(span) * span * span);
  for (int dz = 0; dz < span; ++dz)
    for (int dy = 0; dy < span; ++dy)
      for (int dx = 0; dx < span; ++dx) out->push_back({{x0 + dx, y0 + dy, z0 + dz}, c});
}

}  // namespace kestrel::planning
