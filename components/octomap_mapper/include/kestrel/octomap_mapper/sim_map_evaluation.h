// Closed-loop map evaluation in the simulator: the world's trajectory is rendered (stereo_sim),
// turned into clouds by Kestrel's stereo depth (SGM -> points + free rays), mapped by the Mapper,
// and the result is compared with the simulator's exact geometry:
//  * precision: occupied map voxels with static ground-truth geometry within one voxel (3x3x3);
//  * recall: static ground-truth surface voxels SEEN within max range (the voxel holding the exact
//    first hit of some rendered pixel ray whose Euclidean range is <= max_range, people excluded)
//    with an occupied map voxel within one voxel;
//  * moving-object clearing: map voxels made occupied by a walking person, followed over time
//    against the simulator's person positions until they are free/unknown again.
//
// Frames: `map` (x forward at start, y left, z up), metres; the camera is body-aligned at the body
// pose of the trajectory, its points are in camera_left_optical_frame (z forward, x right, y down).
// Time: simulated seconds from the trajectory start; frame k is at t = k / rate_hz.
#pragma once

#include <octomap/OcTree.h>

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/octomap_mapper/mapper.h"
#include "kestrel/stereo_depth/stereo_depth.h"
#include "kestrel/stereo_sim/world.h"

namespace kestrel::octomap_mapper {

/// Stereo settings for mapping, differing from stereo_depth's defaults in two places (measured in
/// docs/mapping.md): free rays every 4th pixel, because at 640 px, 0.1 m and 7 m a voxel spans
/// fx * res / range = 6 px and the default stride 8 leaves voxel columns no free ray crosses; and SGM
/// uniqueness 15, which rejects SGM filling a textureless area with a neighbouring (person's) disparity.
inline stereo::StereoDepthOptions mapping_depth_options() {
  stereo::StereoDepthOptions o;
  o.cloud.free_ray_stride = 4;
  o.disparity.uniqueness_ratio = 15;
  return o;
}

struct SimMapEvalOptions {
  MapperOptions mapper;               ///< resolution, max range (Euclidean, m), sensor model
  /// Disparity + cloud options (cloud.max_range_m is set to mapper.max_range).
  stereo::StereoDepthOptions depth = mapping_depth_options();
  double rate_hz = 5.0;               ///< map updates per simulated second along the trajectory
  double max_duration_s = -1.0;       ///< s; < 0 = the whole trajectory
  int width = 640;                    ///< px, rendered image size (simulator default intrinsics)
  int height = 480;
  int render_threads = 0;             ///< 0 = all cores
  /// A map voxel whose centre is within this many voxel edges of a person's surface (capsule) is
  /// "occupied by the person"; the person has left it when the distance exceeds it.
  double person_margin_voxels = 1.5;
};

/// Clearing of voxels that a walking person made occupied. An "update" is one inserted frame.
/// A voxel is in CLEAR VIEW at an update when no person is within the margin, its centre projects
/// into the left image at Euclidean range <= max_range - resolution, and the exact rendered depth of
/// that pixel lies at least one voxel beyond it (the pixel's ray passes through the voxel unblocked).
/// updates_to_clear = number of clear-view updates (after the person left) up to and including the
/// one after which the voxel is free or unknown; 0 = cleared before it was ever in clear view.
struct ClearingStats {
  size_t person_voxels = 0;         ///< distinct voxels occupied by a person at some update
  size_t checked = 0;               ///< person left and the voxel was cleared or had >= 1 clear-view update
  size_t cleared = 0;               ///< of checked: back to free/unknown
  size_t not_cleared = 0;           ///< of checked: still occupied at the end (counts in pending_updates)
  int max_updates_to_clear = 0;     ///< over cleared voxels
  int max_pending_updates = 0;      ///< largest clear-view update count of a voxel still occupied at the end
  std::vector<size_t> histogram;    ///< [k] = voxels cleared after k clear-view updates
  /// Of checked: voxels that received a NEW stereo endpoint after the person had left (stereo
  /// artefacts, e.g. SGM filling the textureless wall beside the person with the person's
  /// disparity). The two maxima below are over the other checked voxels, i.e. the mapper's own
  /// clearing when the sensor data is right.
  size_t rehit = 0;
  int max_updates_without_rehit = 0;   ///< over cleared voxels without re-hit
  int max_pending_without_rehit = 0;   ///< over still-occupied voxels without re-hit
  /// Subset whose background (first static surface behind the voxel along the pixel ray, or nothing
  /// within max range) gives stereo no depth: a textureless (uniform) surface or no surface.
  size_t textureless_checked = 0;
  size_t textureless_cleared = 0;
  int textureless_max_updates = 0;
};

struct SimMapEvalResult {
  std::string world;
  size_t frames = 0;
  double duration_s = 0.0;            ///< simulated seconds covered
  size_t points = 0;                  ///< stereo points inserted (all frames)
  size_t free_rays = 0;               ///< free rays inserted (all frames)
  size_t map_occupied = 0;            ///< occupied voxels (finest level) of the final map
  size_t true_positive = 0;           ///< of those, static ground truth within one voxel
  size_t gt_surface_voxels = 0;       ///< static surface voxels seen within max range
  size_t recalled = 0;                ///< of those, an occupied map voxel within one voxel
  size_t gt_textureless_voxels = 0;   ///< of gt_surface_voxels: on a uniform (textureless) material
  size_t recalled_textureless = 0;    ///< of those, recalled
  double precision = 0.0;
  double recall = 0.0;
  double recall_textured = 0.0;       ///< recall over the surface voxels NOT on a textureless material
  ClearingStats clearing;             ///< only meaningful when the world has people
  double render_s = 0.0, depth_s = 0.0, map_s = 0.0, truth_s = 0.0;  ///< wall time per stage
  std::shared_ptr<octomap::OcTree> map;                               ///< the final map
};

/// Runs the whole loop. `progress(done, total)` is called after every frame (may be empty).
/// Throws kestrel::InputError for a world without a usable trajectory and std::invalid_argument for
/// bad options (rate <= 0, image size < 32 px).
SimMapEvalResult evaluate_sim_map(const sim::World& world, const SimMapEvalOptions& options,
                                  const std::function<void(size_t, size_t)>& progress = nullptr);

/// True when p (map frame) is inside a static obstacle or below the ground (people ignored).
bool static_occupied(const sim::World& world, const Eigen::Vector3d& p_map);

}  // namespace kestrel::octomap_mapper
