// Octree nodes -> map-resolution cell changes, as the DDS adapter turns an octree delta
// (kestrel OctreeDelta_ / octomap_mapper::OctreeDelta records) into planner input.
#pragma once

#include <cstdint>
#include <vector>

#include "kestrel/dstar_planner/grid.h"

namespace kestrel::planning {

/// Occupancy probability of an OctoMap log-odds value: the planner's cell cost in [0,1].
float occupancy_cost(float log_odds);

/// Shallowest pruned node expanded (depth 9 = 2^21 voxels); shallower nodes are refused.
constexpr int kMinExpandDepth = 9;

/// Appends the voxel changes of one octree node. `k0..k2` is the node's OctoMap key as leaf
/// iterators report it (the key of the node's centre at its depth); depth 16 = one voxel, depth
/// d < 16 = a pruned node standing for all (2^(16-d))^3 voxels of its cube, each with the node's
/// value. Throws kestrel::InputError for a depth outside [kMinExpandDepth, 16] or non-finite log-odds.
void append_node_changes(uint16_t k0, uint16_t k1, uint16_t k2, int depth, float log_odds,
                         std::vector<CellChange>* out);

}  // namespace kestrel::planning
