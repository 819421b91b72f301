// Scoring an occupancy map against ground truth, for the mission/simulator engineers
// (e.g. with components/stereo_sim's World::occupied(p, t) bound to a fixed t).
#pragma once

#include <Eigen/Core>
#include <octomap/OcTree.h>

#include <functional>

namespace kestrel::octomap_mapper {

struct MapScore {
  size_t predicted_occupied = 0;  ///< occupied map voxels inside bounds and observed region
  size_t true_positive = 0;       ///< of those, with ground-truth occupancy within one voxel
  size_t gt_occupied = 0;         ///< ground-truth occupied voxel centres in bounds and observed region
  size_t recalled = 0;            ///< of those, with an occupied map voxel within one voxel
  double precision = 0.0;         ///< true_positive / predicted_occupied (0 when none predicted)
  double recall = 0.0;            ///< recalled / gt_occupied (0 when no ground truth)
};

struct EvaluationBounds {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();  ///< map frame, metres
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
};

/// Precision/recall of the map's occupied voxels at the tree's finest resolution.
/// "Within one voxel" = in the 3x3x3 voxel neighbourhood. `occupied_gt(p)` answers for a map-frame
/// point; `observed(p)` restricts scoring to what the sensor could see (nullptr = everywhere).
/// Ground truth is sampled at voxel centres, so thin GT surfaces must be modelled as solids.
MapScore evaluate_map(const octomap::OcTree& tree, const std::function<bool(const Eigen::Vector3d&)>& occupied_gt,
                      const EvaluationBounds& bounds,
                      const std::function<bool(const Eigen::Vector3d&)>& observed = nullptr);

}  // namespace kestrel::octomap_mapper
