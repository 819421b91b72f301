#include "kestrel/octomap_mapper/map_evaluation.h"

#include <stdexcept>
#include <vector>

namespace kestrel::octomap_mapper {

MapScore evaluate_map(const octomap::OcTree& tree, const std::function<bool(const Eigen::Vector3d&)>& occupied_gt,
                      const EvaluationBounds& bounds, const std::function<bool(const Eigen::Vector3d&)>& observed) {
  if (!occupied_gt) throw std::invalid_argument("evaluate_map: occupied_gt is required");
  if (!(bounds.min.array() < bounds.max.array()).all())
    throw std::invalid_argument("evaluate_map: bounds.min must be < bounds.max");
  octomap::OcTreeKey kmin, kmax;
  if (!tree.coordToKeyChecked(octomap::point3d(bounds.min.x(), bounds.min.y(), bounds.min.z()), kmin) ||
      !tree.coordToKeyChecked(octomap::point3d(bounds.max.x(), bounds.max.y(), bounds.max.z()), kmax))
    throw std::invalid_argument("evaluate_map: bounds outside the octree");
  // Dense grids over the bounds plus a one-voxel border, so neighbourhood tests need no search.
  int lo[3], n[3];
  for (int i = 0; i < 3; ++i) {
    lo[i] = static_cast<int>(kmin[i]) - 1;
    n[i] = static_cast<int>(kmax[i]) - static_cast<int>(kmin[i]) + 3;
  }
  const size_t cells = static_cast<size_t>(n[0]) * n[1] * n[2];
  if (cells > 400u * 1000u * 1000u) throw std::invalid_argument("evaluate_map: bounds too large");
  std::vector<uint8_t> map_occ(cells, 0), gt_occ(cells, 0);
  auto index = [&](int x, int y, int z) { return (static_cast<size_t>(z) * n[1] + y) * n[0] + x; };
  auto centre = [&](int x, int y, int z) {
    return Eigen::Vector3d(tree.keyToCoord(static_cast<octomap::key_type>(lo[0] + x)),
                           tree.keyToCoord(static_cast<octomap::key_type>(lo[1] + y)),
                           tree.keyToCoord(static_cast<octomap::key_type>(lo[2] + z)));
  };
  for (int z = 0; z < n[2]; ++z)
    for (int y = 0; y < n[1]; ++y)
      for (int x = 0; x < n[0]; ++x) {
        const octomap::OcTreeKey k(static_cast<octomap::key_type>(lo[0] + x), static_cast<octomap::key_type>(lo[1] + y),
                                   static_cast<octomap::key_type>(lo[2] + z));
        const octomap::OcTreeNode* node = tree.search(k);
        map_occ[index(x, y, z)] = node && tree.isNodeOccupied(node);
        gt_occ[index(x, y, z)] = occupied_gt(centre(x, y, z));
      }
  auto any_near = [&](const std::vector<uint8_t>& grid, int x, int y, int z) {
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          if (grid[index(x + dx, y + dy, z + dz)]) return true;
    return false;
  };
  MapScore s;
  for (int z = 1; z < n[2] - 1; ++z)
    for (int y = 1; y < n[1] - 1; ++y)
      for (int x = 1; x < n[0] - 1; ++x) {
        const size_t i = index(x, y, z);
        if (!map_occ[i] && !gt_occ[i]) continue;
        if (observed && !observed(centre(x, y, z))) continue;
        if (map_occ[i]) {
          ++s.predicted_occupied;
          if (any_near(gt_occ, x, y, z)) ++s.true_positive;
        }
        if (gt_occ[i]) {
          ++s.gt_occupied;
          if (any_near(map_occ, x, y, z)) ++s.recalled;
        }
      }
  s.precision = s.predicted_occupied ? double(s.true_positive) / s.predicted_occupied : 0.0;
  s.recall = s.gt_occupied ? double(s.recalled) / s.gt_occupied : 0.0;
  return s;
}

}  // namespace kestrel::octomap_mapper
