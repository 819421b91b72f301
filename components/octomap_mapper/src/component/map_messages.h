// Map topics <-> library types, shared by the DDS adapter, `kestrel map save` and subscribers
// (tests, planner, ground station).
//
// Wire conventions (docs/mapping.md "DDS component"):
//  * /map/delta (kestrel OctreeDelta_): leaves = the library's LeafRecords (final values of touched
//    nodes; depth < 16 = pruned node), deleted always false (the library never emits deletions:
//    a clear or rebuild is a discontinuity). sequence_number = map state the delta produces.
//  * A discontinuity (rebuild swap, clear) starts a NEW session: the mapper publishes an empty
//    delta with the new session followed immediately by a snapshot of that session. A replica
//    that sees a delta of a session it is not synced to waits for a snapshot of that session.
//  * /map/snapshot (kestrel OctreeSnapshot_): octomap.binary = false (OcTree::writeData body,
//    exact log-odds), sequence_number = last delta contained in it.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "kestrel/octomap_mapper/octree_delta.h"
#include "kestrel/rt/msgs.h"

namespace kestrel::octomap_mapper {

using DeltaMsg = kestrel_msg_dds__OctreeDelta_;
using SnapshotMsg = kestrel_msg_dds__OctreeSnapshot_;
using OctomapMsg = octomap_msgs_msg_dds__Octomap_;

void fill_delta_msg(DeltaMsg& msg, const OctreeDelta& delta, uint64_t session, int64_t stamp_ns);
/// Throws kestrel::InputError("map/delta", ...) for deleted leaves, depth > 16 or non-finite values.
OctreeDelta delta_from_msg(const DeltaMsg& msg);

void fill_octomap_msg(OctomapMsg& msg, const OctreeSnapshot& snapshot, int64_t stamp_ns);
void fill_snapshot_msg(SnapshotMsg& msg, const OctreeSnapshot& snapshot, uint64_t session, int64_t stamp_ns);
/// Throws kestrel::InputError("map/snapshot", ...) for a non-OcTree id or a bad resolution.
OctreeSnapshot snapshot_from_msg(const SnapshotMsg& msg);

/// A MapReplica fed straight from the topics, in any arrival order: deltas that arrive before
/// their snapshot (or after a gap) are buffered by (session, sequence) and applied once a snapshot
/// of the same session covers everything before them.
class TopicMapReplica {
 public:
  explicit TopicMapReplica(size_t max_buffered = 512) : max_buffered_(max_buffered) {}
  void on_snapshot(const SnapshotMsg& msg);
  void on_delta(const DeltaMsg& msg);

  bool synced() const { return replica_.state() == MapReplica::State::kSynced; }
  uint64_t session() const { return session_; }
  uint64_t sequence() const { return replica_.sequence(); }
  const octomap::OcTree* tree() const { return replica_.tree(); }
  size_t snapshots_applied() const { return snapshots_; }
  size_t deltas_applied() const { return deltas_; }

 private:
  void drain();
  MapReplica replica_;
  uint64_t session_ = 0;
  std::map<uint64_t, OctreeDelta> pending_;  // sequence -> delta, for pending_session_
  uint64_t pending_session_ = 0;
  size_t max_buffered_;
  size_t snapshots_ = 0, deltas_ = 0;
};

}  // namespace kestrel::octomap_mapper
