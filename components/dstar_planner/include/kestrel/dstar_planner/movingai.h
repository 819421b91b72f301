// Readers for the Moving AI Lab 3D voxel benchmark (Warframe maps): `.3dmap` ("voxel X Y Z"
// then one blocked voxel "x y z" per line) and `.3dscen` ("version 1", the map name, then
// "sx sy sz gx gy gz optimal_cost ratio" per line). Costs of the benchmark: 26-connected,
// 1 / sqrt2 / sqrt3 per move, no corner cutting. Errors throw kestrel::InputError(file, field, line).
#pragma once

#include <string>
#include <vector>

#include "kestrel/dstar_planner/grid.h"

namespace kestrel::planning {

struct VoxelMap {
  int size_x = 0, size_y = 0, size_z = 0;
  std::vector<Index3> blocked;
};

struct VoxelScenario {
  Index3 start, goal;
  double optimal_cost = 0;
  double ratio = 0;
  int line = 0;
};

VoxelMap load_voxel_map(const std::string& path);
std::vector<VoxelScenario> load_voxel_scenarios(const std::string& path);

/// Grid options that reproduce the benchmark's move model with cell units (resolution 1,
/// no inflation, free cells cost 0); pair with SearchOptions{cost_scale = 0}.
GridOptions voxel_benchmark_grid_options();
/// Fills `grid` (built with voxel_benchmark_grid_options()) with the map: bounds exactly the
/// map box, blocked voxels occupied, the rest free.
void fill_voxel_grid(const VoxelMap& map, PlanningGrid* grid);

}  // namespace kestrel::planning
