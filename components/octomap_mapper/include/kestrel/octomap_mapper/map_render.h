// Pictures of a map like the thesis's Figs 4.9-4.21: a top view (x right, y up) and a side view
// (x right, z up) side by side, occupied voxels coloured by height (jet colour map), a 1 m grid,
// and optional trajectory (camera/body positions) and planned path overlays. Drawn with OpenCV.
#pragma once

#include <Eigen/Core>
#include <octomap/OcTree.h>
#include <opencv2/core.hpp>

#include <vector>

namespace kestrel::octomap_mapper {

struct RenderOptions {
  double pixels_per_metre = 0.0;  ///< 0 = fit the map into max_width
  int max_width = 1600;           ///< pixels, both views together
  bool draw_grid = true;          ///< 1 m grid (thesis Fig. 4.7)
  bool draw_free = false;         ///< also draw free voxels (light grey) in the top view
};

/// map-frame positions, metres
struct RenderOverlays {
  std::vector<Eigen::Vector3d> trajectory;  ///< drawn in red
  std::vector<Eigen::Vector3d> path;        ///< drawn in green
};

/// BGR 8-bit image. Throws std::invalid_argument for an empty map without overlays.
cv::Mat render_map(const octomap::OcTree& tree, const RenderOverlays& overlays = {}, const RenderOptions& options = {});

}  // namespace kestrel::octomap_mapper
