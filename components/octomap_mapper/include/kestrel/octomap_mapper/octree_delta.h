// Octree deltas and snapshots: what the DDS adapter publishes so that remote replicas of the map
// (planner, ground station) stay exactly equal to the mapper's tree.
//
// Semantics
//  * The mapper numbers its map states: state s is the tree after s updates (s = 0: empty or as
//    loaded at start-up). Delta s turns state s-1 into state s.
//  * OctreeDelta::records hold the FINAL value of every node the update touched, as OctoMap leaves:
//    depth 16 = one voxel; depth < 16 = a node that the update pruned (its 8 children collapsed
//    into it with this value, which is how a deleted/pruned leaf is represented). Keys use
//    OctoMap's convention for a node at depth d: the key of the node's centre (as reported by
//    OcTree leaf iterators), i.e. search(key, depth) finds it.
//  * requires_snapshot = true marks a discontinuity (map cleared or rebuilt after a loop closure,
//    map loaded): the delta has no records and replicas must wait for a snapshot.
//  * OctreeSnapshot carries OctoMap's own serialisation of the whole tree WITHOUT the ASCII file
//    header, exactly like octomap_msgs/Octomap.data: binary = true is OcTree::writeBinaryData (free/
//    occupied only, lossy, what ROS tools expect), binary = false is OcTree::writeData (full log-odds,
//    exact). Only a full snapshot can seed an exact replica.
#pragma once

#include <octomap/OcTree.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/octomap_mapper/fast_integrator.h"

namespace kestrel::octomap_mapper {

struct OctreeDelta {
  uint64_t sequence = 0;           ///< map state this delta produces (previous state = sequence - 1)
  double resolution = 0.1;         ///< metres (must match the replica's tree)
  bool requires_snapshot = false;  ///< discontinuity: replicas must resynchronise from a snapshot
  std::vector<LeafRecord> records; ///< final values of touched nodes (see header comment)
};

struct OctreeSnapshot {
  uint64_t sequence = 0;    ///< map state the bytes correspond to
  double resolution = 0.1;  ///< metres
  bool binary = false;      ///< true: writeBinaryData (lossy); false: writeData (exact)
  std::string id = "OcTree";
  std::string data;         ///< OctoMap stream bytes, no ASCII header (octomap_msgs convention)
};

/// Serialises the tree at `sequence` (the tree is not modified; a binary snapshot of an unpruned
/// tree is written as is, OctoMap's writeBinaryConst semantics).
OctreeSnapshot make_snapshot(const octomap::OcTree& tree, uint64_t sequence, bool binary = false);
/// True when data[begin, end) is exactly one OctoMap node stream of a tree at most 16 levels deep
/// with finite log-odds: binary = writeBinaryData's 2-byte child masks, else writeData's
/// {f32 log-odds, u8 child bits} per node. OctoMap's own readers trust their input (recursion
/// without bound, and past the end of the stream they branch on an uninitialised child byte), so
/// every Kestrel reader checks with this first.
bool valid_octomap_stream(const std::string& data, size_t begin, bool binary);
/// Reconstructs the tree of a snapshot. Throws kestrel::InputError("snapshot", ...) on bad bytes.
std::unique_ptr<octomap::OcTree> tree_from_snapshot(const OctreeSnapshot& snapshot);

/// Compact little-endian wire encoding of a delta ("KOD1", u64 sequence, f64 resolution, u8 flags,
/// u32 count, count x {u16 k0,k1,k2; u8 depth; f32 log_odds}). decode throws kestrel::InputError
/// (source "octree delta") on truncated/corrupt bytes or NaN values.
std::vector<uint8_t> encode_delta(const OctreeDelta& delta);
OctreeDelta decode_delta(const std::vector<uint8_t>& bytes);

/// A remote copy of the mapper's tree, fed by snapshots and deltas in any arrival order.
class MapReplica {
 public:
  enum class State { kNeedsSnapshot, kSynced };

  MapReplica() = default;

  /// Replaces the tree. Only full (binary = false) snapshots give an exact replica; a binary
  /// snapshot is accepted (state synced) but its log-odds are OctoMap's max-likelihood values.
  void apply(const OctreeSnapshot& snapshot);
  /// Applies delta `sequence` if it directly follows the current state; older deltas are ignored;
  /// a gap or a requires_snapshot delta moves the replica to kNeedsSnapshot. Returns true when the
  /// delta was applied.
  bool apply(const OctreeDelta& delta);

  State state() const { return state_; }
  uint64_t sequence() const { return sequence_; }
  /// nullptr before the first snapshot.
  const octomap::OcTree* tree() const { return tree_.get(); }
  size_t gaps_detected() const { return gaps_; }

 private:
  std::unique_ptr<octomap::OcTree> tree_;
  State state_ = State::kNeedsSnapshot;
  uint64_t sequence_ = 0;
  size_t gaps_ = 0;
};

}  // namespace kestrel::octomap_mapper
