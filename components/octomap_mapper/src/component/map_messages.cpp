#include "map_messages.h"

#include <cmath>

#include "kestrel/common/error.h"
#include "kestrel/rt/convert.h"

namespace kestrel::octomap_mapper {

void fill_delta_msg(DeltaMsg& msg, const OctreeDelta& delta, uint64_t session, int64_t stamp_ns) {
  rt::fill_header(msg.header, stamp_ns, "map");
  msg.sequence_number = delta.sequence;
  msg.session = session;
  msg.resolution = delta.resolution;
  rt::resize_sequence(msg.leaves, delta.records.size());
  for (size_t i = 0; i < delta.records.size(); ++i) {
    const LeafRecord& r = delta.records[i];
    auto& l = msg.leaves._buffer[i];
    l.k0 = r.key[0];
    l.k1 = r.key[1];
    l.k2 = r.key[2];
    l.depth = r.depth;
    l.deleted = false;
    l.log_odds = r.log_odds;
  }
}

OctreeDelta delta_from_msg(const DeltaMsg& msg) {
  OctreeDelta d;
  d.sequence = msg.sequence_number;
  d.resolution = msg.resolution;
  if (!std::isfinite(d.resolution) || d.resolution <= 0) throw InputError("map/delta", "resolution", "must be > 0");
  d.records.resize(msg.leaves._length);
  for (uint32_t i = 0; i < msg.leaves._length; ++i) {
    const auto& l = msg.leaves._buffer[i];
    if (l.deleted) throw InputError("map/delta", "leaves.deleted", "deleted leaves are not supported");
    if (l.depth > 16) throw InputError("map/delta", "leaves.depth", "depth > 16");
    if (!std::isfinite(l.log_odds)) throw InputError("map/delta", "leaves.log_odds", "not finite");
    d.records[i].key = octomap::OcTreeKey(l.k0, l.k1, l.k2);
    d.records[i].depth = l.depth;
    d.records[i].log_odds = l.log_odds;
  }
  return d;
}

void fill_octomap_msg(OctomapMsg& msg, const OctreeSnapshot& snapshot, int64_t stamp_ns) {
  rt::fill_header(msg.header, stamp_ns, "map");
  msg.binary = snapshot.binary;
  rt::set_string(msg.id, snapshot.id);
  msg.resolution = snapshot.resolution;
  rt::assign_sequence(msg.data, reinterpret_cast<const int8_t*>(snapshot.data.data()), snapshot.data.size());
}

void fill_snapshot_msg(SnapshotMsg& msg, const OctreeSnapshot& snapshot, uint64_t session, int64_t stamp_ns) {
  rt::fill_header(msg.header, stamp_ns, "map");
  msg.sequence_number = snapshot.sequence;
  msg.session = session;
  fill_octomap_msg(msg.octomap, snapshot, stamp_ns);
}

OctreeSnapshot snapshot_from_msg(const SnapshotMsg& msg) {
  OctreeSnapshot s;
  s.sequence = msg.sequence_number;
  s.resolution = msg.octomap.resolution;
  s.binary = msg.octomap.binary;
  s.id = rt::get_string(msg.octomap.id);
  if (s.id != "OcTree") throw InputError("map/snapshot", "octomap.id", "expected OcTree, got '" + s.id + "'");
  if (!std::isfinite(s.resolution) || s.resolution <= 0)
    throw InputError("map/snapshot", "octomap.resolution", "must be > 0");
  s.data.assign(reinterpret_cast<const char*>(msg.octomap.data._buffer), msg.octomap.data._length);
  return s;
}

void TopicMapReplica::on_snapshot(const SnapshotMsg& msg) {
  OctreeSnapshot s = snapshot_from_msg(msg);
  if (synced() && msg.session == session_ && s.sequence <= replica_.sequence()) return;  // nothing new
  replica_.apply(s);
  session_ = msg.session;
  ++snapshots_;
  if (pending_session_ != session_) pending_.clear();
  pending_session_ = session_;
  drain();
}

void TopicMapReplica::on_delta(const DeltaMsg& msg) {
  if (msg.session != pending_session_) {  // a new session: old deltas are useless
    pending_.clear();
    pending_session_ = msg.session;
  }
  pending_[msg.sequence_number] = delta_from_msg(msg);
  while (pending_.size() > max_buffered_) pending_.erase(pending_.begin());
  drain();
}

void TopicMapReplica::drain() {
  if (!synced() || pending_session_ != session_) return;
  while (!pending_.empty() && pending_.begin()->first <= replica_.sequence()) pending_.erase(pending_.begin());
  while (!pending_.empty() && pending_.begin()->first == replica_.sequence() + 1) {
    if (replica_.apply(pending_.begin()->second)) ++deltas_;
    pending_.erase(pending_.begin());
    if (!synced()) return;
  }
}

}  // namespace kestrel::octomap_mapper
