// A small analytic scene (solid boxes and vertical cylinders) rendered into stereo-like depth
// frames from a pinhole camera, for the mapper's tests and `kestrel bench map`. It is not the
// simulator (components/stereo_sim); it only has to give realistic ray geometry: 640x480 pixels,
// depth noise growing with z^2 like stereo, textureless surfaces and sky that give no depth.
//
// Frames: world = `map` (z up); camera = camera optical frame (x right, y down, z forward); metres.
#pragma once

#include <Eigen/Geometry>

#include <cstdint>
#include <vector>

namespace kestrel::octomap_mapper {

struct SceneBox {
  Eigen::Vector3d min, max;  ///< axis-aligned, world frame, metres
  bool textured = true;      ///< false: stereo finds no depth on it (pixels become free rays)
};

struct SceneCylinder {
  Eigen::Vector2d centre;  ///< x, y in world, metres
  double radius = 0.3;
  double z_min = 0.0, z_max = 1.8;
  bool textured = true;
};

struct PinholeCamera {
  int width = 640, height = 480;
  double fx = 525.0, fy = 525.0, cx = 319.5, cy = 239.5;
  double baseline = 0.12;          ///< metres, for the stereo noise model
  double disparity_sigma = 0.0;    ///< px; 0 = exact depth
  double max_depth = 12.0;         ///< farther hits give no depth (free ray)
  int stride = 1;                  ///< render every stride-th pixel in both directions
};

/// One rendered frame: valid depth pixels as points, others as free rays (camera frame).
struct DepthFrame {
  std::vector<Eigen::Vector3f> points;    ///< camera optical frame, metres
  /// Free-space ends (Mapper::insert convention) at max_depth along the pixel ray, camera optical
  /// frame, metres: beyond the mappers' max range, i.e. "free up to max range".
  std::vector<Eigen::Vector3f> free_rays;
};

class SyntheticScene {
 public:
  std::vector<SceneBox> boxes;
  std::vector<SceneCylinder> cylinders;

  /// A 14 x 10 x 3 m room with furniture-like boxes and pillars (floor at z = 0).
  static SyntheticScene room();

  /// Nearest hit along a world ray; returns false if nothing is hit. `textured` tells whether the
  /// surface hit gives stereo depth.
  bool raycast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double* t, bool* textured) const;
  /// Solid-occupancy ground truth (inside any primitive).
  bool occupied(const Eigen::Vector3d& p) const;

  DepthFrame render(const PinholeCamera& camera, const Eigen::Isometry3d& T_world_camera, uint32_t seed = 1) const;
};

/// Camera pose looking along world direction `forward` (horizontal), optical frame convention.
Eigen::Isometry3d camera_pose_looking(const Eigen::Vector3d& position, double yaw_rad, double pitch_rad = 0.0);

}  // namespace kestrel::octomap_mapper
