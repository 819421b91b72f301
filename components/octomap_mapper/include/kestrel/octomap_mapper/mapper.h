// The mapper: stereo point clouds at poses -> octomap::OcTree in the `map` frame, with moving-object
// clearing, a keyframe cloud store for re-integration after loop closure, octree deltas for
// replicas, and persistence (.bt/.ot, periodic atomic autosave, load at start-up).
//
// Threading: insert(), update_poses(), poll_rebuild(), tree() and the snapshot/save calls must be
// made from one thread (the DDS adapter's). Only the rebuild after update_poses() runs in a
// background thread, on its own tree; the finished tree is swapped in by insert()/poll_rebuild().
#pragma once

#include <Eigen/Geometry>
#include <octomap/OcTree.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "kestrel/octomap_mapper/fast_integrator.h"
#include "kestrel/octomap_mapper/octree_delta.h"

namespace kestrel {
class Parameters;
}

namespace kestrel::octomap_mapper {

struct MapperOptions {
  double resolution = 0.1;          ///< voxel edge, metres
  double max_range = 7.0;           ///< metres; farther points only clear free space up to here
  double prob_hit = 0.7;            ///< sensor model P(occupied | hit)
  double prob_miss = 0.4;           ///< sensor model P(occupied | pass-through)
  double clamping_min = 0.1192;     ///< probability clamp (OctoMap defaults)
  double clamping_max = 0.971;
  double occupancy_threshold = 0.5; ///< a voxel is occupied above this probability
  /// Log-odds applied instead of the miss to a currently occupied voxel crossed by a free ray, so a
  /// person who walks away is cleared within 2 frames even after many hits (3.47 - 2*2.0 < 0).
  /// 0 disables it: the map is then identical to OcTree::insertPointCloud.
  double dynamic_clear_log_odds = -2.0;
  /// The dynamic clearing miss only applies where a free ray passes within this distance (voxel
  /// edges) of the voxel's centre; rays that merely clip a voxel give the plain miss. 0 = any crossing.
  double dynamic_clear_core_radius = 0.0;
  /// Hit memory of dynamic clearing (per-voxel hit counts, bounded: HitHistory). The boosted miss
  /// only applies to a voxel hit in fewer than dynamic_clear_max_hits updates (a person walking past
  /// is hit in a few), and a voxel hit in at least dynamic_clear_floor_hits updates gets half the
  /// plain miss and is never pushed below one miss under the occupancy threshold, so a thin plate
  /// seen edge-on (most rays pass it) is occupied again by its next hit instead of needing three,
  /// and a hit outweighs four see-through updates. Counted in map updates
  /// (16 = 3.2 s of hits at 5 Hz, 0.8 s at 20 Hz). max_hits 0 = the unconditional boost, no floor.
  int dynamic_clear_max_hits = 16;
  int dynamic_clear_floor_hits = 4;  ///< [1, 255] updates
  /// A voxel hit in n > this many updates gets its miss scaled by this / n (IntegratorOptions::
  /// dynamic_clear_confident_hits): structure seen in many updates is not erased by a short run of
  /// see-through updates from a new viewpoint (the soak's radar wing, hit in 12-255 updates on earlier
  /// legs, was cleared by the ~20 edge-on updates of each approach). [0, 255]; 0 = off.
  int dynamic_clear_confident_hits = 16;

  bool ground_filter = false;       ///< drop endpoints below ground_z (map frame) before insertion
  double ground_z = 0.05;           ///< metres, map frame
  int threads = 2;                  ///< ray-traversal workers
  bool keep_keyframes = true;       ///< store clouds for re-integration after pose updates
  /// update_poses() rebuilds only if some keyframe's stored points would move by more than this many
  /// voxel edges: |translation change| + rotation angle * lever arm (max_range, or the keyframe's
  /// farthest point/free end when the range is unlimited) > rebuild_min_shift_voxels * resolution.
  /// 0.5 = half a voxel (0.05 m, i.e. 0.41 degrees at 7 m); smaller shifts cannot move a
  /// surface out of its voxel for more than a fraction of the rays. 0 = any pose change rebuilds.
  double rebuild_min_shift_voxels = 0.5;
  std::string autosave_path;        ///< "" = no autosave; .bt or .ot
  double autosave_period_s = 30.0;  ///< seconds between autosaves (checked in insert/maybe_autosave)
  std::string load_path;            ///< map to continue from at start-up ("" = start empty)

  /// Reads the keys above from component parameters (same names); unknown keys are left for the
  /// caller's reject_unknown(). Throws kestrel::InputError for out-of-range values.
  static MapperOptions from_parameters(const Parameters& params);
};

/// One stored keyframe.
struct Keyframe {
  int64_t node_id = -1;
  std::vector<Eigen::Vector3f> points;     ///< camera optical frame
  std::vector<Eigen::Vector3f> free_rays;  ///< free-space end points, camera optical frame (see insert)
  Eigen::Isometry3d T_map_camera = Eigen::Isometry3d::Identity();
  /// Pose the frame is integrated at in the current map (or in the rebuild about to replace it);
  /// update_poses() measures shifts against it, so many small corrections still add up to a rebuild.
  Eigen::Isometry3d T_map_camera_mapped = Eigen::Isometry3d::Identity();
};

struct InsertResult {
  IntegrationStats stats;
  OctreeDelta delta;        ///< what changed (sequence = new map state)
  bool rebuilt = false;     ///< a re-integrated tree was swapped in before this insert
};

class Mapper {
 public:
  explicit Mapper(MapperOptions options = {});
  ~Mapper();
  Mapper(const Mapper&) = delete;
  Mapper& operator=(const Mapper&) = delete;

  /// Inserts one frame. `points_camera`: valid stereo points, camera optical frame, metres (non-finite
  /// points are dropped). `free_rays_camera`: pixels with no or too-far depth, each as the END of the
  /// known free space along its ray (camera optical frame, metres; stereo::PointCloud::free_rays):
  /// the voxels from the camera up to the end's voxel are updated as free, nothing as occupied. An
  /// end at or beyond max_range frees up to max_range (exactly like a too-far point in OctoMap);
  /// zero/non-finite ends are ignored. `node_id` >= 0 stores the frame as keyframe `node_id` (replacing an older one with the
  /// same id). Throws kestrel::InputError("T_map_camera", ...) for a non-finite pose.
  InsertResult insert(const std::vector<Eigen::Vector3f>& points_camera,
                      const std::vector<Eigen::Vector3f>& free_rays_camera, const Eigen::Isometry3d& T_map_camera,
                      int64_t node_id = -1);

  /// New poses for stored keyframes (e.g. after a loop closure); all are stored. If some keyframe
  /// moved by more than rebuild_min_shift_voxels against the pose it is mapped at, starts a
  /// background rebuild of the whole map from the keyframe store at the new poses (keyframes inserted
  /// while it runs are replayed onto the new tree at swap time) and returns how many keyframes moved
  /// that much; otherwise returns 0 and the map stays as it is. Unknown ids are ignored. Throws
  /// kestrel::InputError for a non-finite pose (before storing any).
  size_t update_poses(const std::map<int64_t, Eigen::Isometry3d>& T_map_camera_by_node);
  /// Swaps in a finished rebuild. Returns the requires_snapshot delta if it did.
  std::optional<OctreeDelta> poll_rebuild();
  bool rebuild_running() const;
  /// Blocks until a running rebuild finishes and swaps it in (tests, shutdown).
  std::optional<OctreeDelta> wait_for_rebuild();

  /// The current map. The reference is valid until the next insert(), poll_rebuild(),
  /// wait_for_rebuild() or clear() (a rebuild swaps the tree object).
  const octomap::OcTree& tree() const { return *tree_; }
  uint64_t sequence() const { return sequence_; }
  OctreeSnapshot snapshot(bool binary = false) const { return make_snapshot(*tree_, sequence_, binary); }
  const std::map<int64_t, Keyframe>& keyframes() const { return keyframes_; }
  const MapperOptions& options() const { return options_; }
  /// Per-voxel hit counts of the current map (dynamic_clear_max_hits); seeded from a loaded map.
  const HitHistory& hit_history() const { return *history_; }

  /// Clears the map (the keyframe store too); returns the requires_snapshot delta.
  OctreeDelta clear();
  /// Saves atomically (.bt or .ot by extension).
  void save(const std::string& path) const;
  /// Autosaves if autosave_path is set and the period elapsed; returns true when it saved.
  bool maybe_autosave(std::chrono::steady_clock::time_point now = std::chrono::steady_clock::now());

 private:
  std::unique_ptr<octomap::OcTree> make_tree() const;
  void configure_tree(octomap::OcTree& tree) const;
  IntegrationStats integrate(octomap::OcTree& tree, HitHistory* history, const Keyframe& frame,
                             std::vector<LeafRecord>* changed);
  OctreeDelta discontinuity();
  /// Longest distance from the camera at which a stored ray of `frame` can change the map (m).
  double lever_arm(const Keyframe& frame) const;

  MapperOptions options_;
  FastIntegrator integrator_;
  std::unique_ptr<octomap::OcTree> tree_;
  std::unique_ptr<HitHistory> history_;  ///< tree_'s hit counts (swapped with it after a rebuild)
  uint64_t sequence_ = 0;
  std::map<int64_t, Keyframe> keyframes_;
  std::vector<int64_t> inserted_during_rebuild_;
  std::chrono::steady_clock::time_point last_autosave_;

  std::thread rebuild_thread_;
  std::atomic<bool> rebuild_done_{false};
  bool rebuild_active_ = false;
  std::unique_ptr<octomap::OcTree> rebuilt_tree_;
  std::unique_ptr<HitHistory> rebuilt_history_;
};

}  // namespace kestrel::octomap_mapper
