#include "kestrel/dstar_planner/movingai.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "kestrel/common/error.h"

namespace kestrel::planning {

VoxelMap load_voxel_map(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "file", "cannot open");
  VoxelMap m;
  std::string line, word;
  int n = 0;
  if (!std::getline(in, line)) throw InputError(path, "header", "empty file", 1);
  ++n;
  {
    std::istringstream ss(line);
    if (!(ss >> word >> m.size_x >> m.size_y >> m.size_z) || word != "voxel")
      throw InputError(path, "header", "expected 'voxel X Y Z'", n);
    if (m.size_x <= 0 || m.size_y <= 0 || m.size_z <= 0 || double(m.size_x) * m.size_y * m.size_z > 2e8)
      throw InputError(path, "header", "implausible map size", n);
  }
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ss(line);
    Index3 c;
    std::string rest;
    if (!(ss >> c.x >> c.y >> c.z) || (ss >> rest)) throw InputError(path, "voxel", "expected 'x y z'", n);
    if (c.x < 0 || c.y < 0 || c.z < 0 || c.x >= m.size_x || c.y >= m.size_y || c.z >= m.size_z)
      throw InputError(path, "voxel", "outside the map box", n);
    m.blocked.push_back(c);
  }
  return m;
}

std::vector<VoxelScenario> load_voxel_scenarios(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "file", "cannot open");
  std::string line;
  int n = 0;
  if (!std::getline(in, line)) throw InputError(path, "version", "empty file", 1);
  ++n;
  if (line.rfind("version", 0) != 0) throw InputError(path, "version", "expected 'version 1'", n);
  if (!std::getline(in, line)) throw InputError(path, "map", "missing map name line", 2);
  ++n;
  std::vector<VoxelScenario> out;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ss(line);
    VoxelScenario s;
    s.line = n;
    if (!(ss >> s.start.x >> s.start.y >> s.start.z >> s.goal.x >> s.goal.y >> s.goal.z >> s.optimal_cost >> s.ratio))
      throw InputError(path, "scenario", "expected 'sx sy sz gx gy gz cost ratio'", n);
    if (!std::isfinite(s.optimal_cost) || s.optimal_cost < 0)
      throw InputError(path, "optimal_cost", "not a finite non-negative number", n);
    out.push_back(s);
  }
  return out;
}

GridOptions voxel_benchmark_grid_options() {
  GridOptions o;
  o.map_resolution = 1.0;
  o.resolution = 1.0;
  o.safety_radius = 0.0;
  o.unknown_cost = 0.0;
  o.grow_margin_cells = 0;
  return o;
}

void fill_voxel_grid(const VoxelMap& map, PlanningGrid* grid) {
  grid->grow_to_include(CellBox{{0, 0, 0}, {map.size_x, map.size_y, map.size_z}});
  std::vector<CellChange> ch;
  ch.reserve(map.blocked.size());
  for (const Index3& c : map.blocked) ch.push_back({c, 1.0f});
  grid->apply_changes(ch, nullptr);
}

}  // namespace kestrel::planning
