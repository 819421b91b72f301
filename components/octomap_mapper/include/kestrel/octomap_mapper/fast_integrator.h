// Kestrel's own point-cloud insertion into an octomap::OcTree.
//
// Produces the same tree as OctoMap's
//   OcTree::insertPointCloud(cloud, origin, max_range, /*lazy_eval=*/false, /*discretize=*/false)
// (same keys, bit-identical log-odds, same pruning) but much faster:
//  * rays are traversed with the same 3D DDA arithmetic as OcTreeBaseImpl::computeRayKeys, but the
//    visited keys are marked in a dense bitmap covering the frame's key bounding box (no hashing);
//  * the rays of a frame are split over worker threads, each with its own bitmap, OR-merged after;
//  * occupied-wins-over-free is a bitwise AND-NOT of the two bitmaps;
//  * the unique keys are Morton-sorted and applied in ONE recursive descent of the tree that visits
//    every touched inner node once, with OctoMap's exact update rules (early abort at the clamping
//    bound, expansion of pruned nodes, log-odds addition with clamping, prune-or-update-parent).
//
// Frames: all coordinates here are in the tree's frame (`map`), metres, float32 like OctoMap.
#pragma once

#include <octomap/OcTree.h>

#include <cstdint>
#include <vector>

namespace kestrel::octomap_mapper {

/// One leaf (or pruned inner node) of an octree: OctoMap key of the node (as OctoMap's leaf
/// iterators report it, i.e. the key of the node's centre), depth (16 = finest voxel) and log-odds.
struct LeafRecord {
  octomap::OcTreeKey key;
  uint8_t depth = 16;
  float log_odds = 0.0f;
};

struct IntegratorOptions {
  /// Points farther than this from the origin only clear free space up to this range (OctoMap's
  /// max-range semantics); < 0 = unlimited.
  double max_range = 7.0;
  /// Worker threads for ray traversal (1 = no threads spawned).
  int threads = 2;
  /// Extra miss applied (instead of the sensor's miss) to a voxel that is currently OCCUPIED and
  /// crossed by a free ray this frame: it makes moving objects disappear within a couple of frames.
  /// 0 = plain OctoMap behaviour (the result is then identical to insertPointCloud). Log-odds, <= 0.
  float dynamic_clear_log_odds = 0.0f;
  /// Limits the dynamic clearing miss to voxels that some free ray of the frame passes within this
  /// distance of the voxel's centre, in voxel edges (0.5 = the inscribed sphere); voxels that free
  /// rays only clip keep the sensor's plain miss. 0 = every crossed voxel (the original rule).
  /// Unused while dynamic_clear_log_odds == 0. Costs one extra scalar traversal of the frame's rays.
  double dynamic_clear_core_radius = 0.0;
  /// Hit memory of dynamic clearing (needs a HitHistory passed to insert()). The boosted miss only
  /// applies to a voxel hit in fewer than dynamic_clear_max_hits updates (a person walking past is
  /// hit in a few), and a voxel hit in at least dynamic_clear_floor_hits updates gets half the plain
  /// miss and is never pushed below one miss under the occupancy threshold, so a thin plate seen
  /// edge-on (most rays pass it) is occupied again by its next hit instead of needing three, and a
  /// hit outweighs four see-through updates. Counted in updates, not
  /// seconds (16 = 3.2 s of hits at 5 Hz, 0.8 s at 20 Hz). max_hits 0 = off (the unconditional
  /// boost, no floor). Unused while dynamic_clear_log_odds == 0.
  int dynamic_clear_max_hits = 0;
  int dynamic_clear_floor_hits = 4;  ///< [1, 255]; see dynamic_clear_max_hits
  /// Confidence of established voxels (needs the hit memory): a voxel hit in n > this many updates
  /// gets its (half) miss scaled by this / n, so see-through updates undo hits in proportion to how
  /// many there were (a voxel hit in 250 updates needs ~16x the see-through updates of one hit in
  /// 16). Such voxels are never boosted (n >= dynamic_clear_max_hits), so people, hit in a few
  /// updates, still clear as before. 0 = off.
  int dynamic_clear_confident_hits = 0;
  /// Use the portable scalar ray kernel even where the AVX2 kernel could run (benchmarks, tests).
  bool force_scalar = false;
};

/// Per-voxel count of the map updates in which the voxel was hit (an endpoint fell in it), the
/// state behind IntegratorOptions::dynamic_clear_max_hits / dynamic_clear_floor_hits. It belongs to one tree (a rebuilt tree
/// gets its own). Open addressing over 48-bit Morton codes, one 64-bit slot per voxel at <= 1/2
/// load (<= 16 bytes a voxel), counts saturating at 255. Bounded: at most `max_voxels` records;
/// voxels hit for the first time after that get none (they are boosted while occupied, no floor)
/// and are counted in dropped().
class HitHistory {
 public:
  explicit HitHistory(size_t max_voxels = size_t{1} << 22);
  /// Updates in which the voxel with this Morton code was hit (0 = never, or no record).
  unsigned count(uint64_t morton) const;
  /// One more hit update (saturating at 255).
  void add_hit(uint64_t morton, unsigned hits = 1);
  size_t size() const { return size_; }
  size_t dropped() const { return dropped_; }
  size_t max_voxels() const { return max_voxels_; }
  size_t memory_bytes() const { return slots_.capacity() * sizeof(uint64_t); }
  void clear();

 private:
  size_t find_slot(uint64_t morton) const;  // slot holding `morton`, or the empty slot ending its probe
  void grow();

  std::vector<uint64_t> slots_;  // (morton << 8) | count, count >= 1; 0 = empty
  size_t size_ = 0;
  size_t dropped_ = 0;
  size_t max_voxels_;
};

/// Statistics of one integration.
struct IntegrationStats {
  size_t points = 0;          ///< endpoints given
  size_t free_rays = 0;       ///< rays given that only clear
  size_t free_keys = 0;       ///< unique voxels updated as free
  size_t occupied_keys = 0;   ///< unique voxels updated as occupied
  size_t skipped_keys = 0;    ///< updates skipped because the voxel already sat at the clamping bound
  size_t boosted_keys = 0;    ///< free updates that used the dynamic clearing miss
  size_t overflow_keys = 0;   ///< keys outside the dense bitmap (handled by sort+unique)
  int threads_used = 1;
  const char* kernel = "scalar";  ///< ray kernel that ran: "avx2" (runtime-dispatched) or "scalar"
};

class FastIntegrator {
 public:
  explicit FastIntegrator(IntegratorOptions options = {});

  /// Inserts `points` (endpoints, map frame) seen from `origin`. `free_ray_ends` end rays that
  /// returned no valid depth (or a too-far one) and never mark occupancy: an end beyond `max_range`
  /// clears from the origin up to `max_range` exactly like a too-far endpoint in OctoMap; an end
  /// within range clears the voxels from the origin up to, excluding, the end's voxel (the traversal
  /// OctoMap uses for a measured ray, without the hit).
  /// If `changed` is non-null it receives the final state of every tree node the update touched
  /// (leaves at depth 16 or pruned parents at depth < 16), Morton-ordered, for octree deltas.
  /// `history` (this tree's hit counts) is read and updated when dynamic clearing and
  /// dynamic_clear_max_hits are on; without it the boost applies to every occupied voxel crossed.
  IntegrationStats insert(octomap::OcTree& tree, const std::vector<octomap::point3d>& points,
                          const octomap::point3d& origin,
                          const std::vector<octomap::point3d>& free_ray_ends = {},
                          std::vector<LeafRecord>* changed = nullptr, HitHistory* history = nullptr);

  const IntegratorOptions& options() const { return options_; }

 private:
  IntegratorOptions options_;
};

/// Applies externally computed node states (e.g. an OctreeDelta) to `tree`: each record makes the
/// node at (key, depth) a leaf with that log-odds (creating/expanding its ancestors, deleting its
/// children), then the touched inner nodes are pruned or get their max-child occupancy, exactly as
/// OctoMap's updateNode(lazy_eval=false) leaves them. Throws std::invalid_argument for depth 0/>16.
void apply_leaf_records(octomap::OcTree& tree, std::vector<LeafRecord> records);

/// Seeds `history` from a map loaded from disk (whose hit counts were not saved): every occupied
/// voxel gets the fewest hit updates that explain its log-odds, ceil(log_odds / hit log-odds).
void seed_hit_history(const octomap::OcTree& tree, HitHistory* history);

/// All leaves of `tree` in OctoMap leaf-iterator order (for leaf-by-leaf comparisons).
std::vector<LeafRecord> collect_leaves(const octomap::OcTree& tree);

/// Leaf-by-leaf comparison: same keys, depths and bit-identical log-odds. On mismatch, `why`
/// (if given) describes the first difference.
bool trees_identical(const octomap::OcTree& a, const octomap::OcTree& b, std::string* why = nullptr);

/// 48-bit Morton code of a key (bit order matching OctoMap's child index: x lowest).
uint64_t morton_code(const octomap::OcTreeKey& key);

}  // namespace kestrel::octomap_mapper
