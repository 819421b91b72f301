#include "kestrel/octomap_mapper/octree_delta.h"

#include <cmath>
#include <cstring>
#include <sstream>

#include "kestrel/common/error.h"

namespace kestrel::octomap_mapper {
namespace {

constexpr char kMagic[4] = {'K', 'O', 'D', '1'};
constexpr size_t kRecordBytes = 3 * 2 + 1 + 4;

template <typename T>
void put(std::vector<uint8_t>& out, T v) {
  uint8_t b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // the wire format is little-endian, like every Kestrel target
  for (uint8_t x : b) out.push_back(x);
}

class Reader {
 public:
  Reader(const std::vector<uint8_t>& bytes, size_t start) : bytes_(bytes), pos_(start) {}
  template <typename T>
  T get(const char* field) {
    if (pos_ + sizeof(T) > bytes_.size())
      throw InputError("octree delta", field, "truncated at byte " + std::to_string(pos_));
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  size_t remaining() const { return bytes_.size() - pos_; }

 private:
  const std::vector<uint8_t>& bytes_;
  size_t pos_;
};

}  // namespace

OctreeSnapshot make_snapshot(const octomap::OcTree& tree, uint64_t sequence, bool binary) {
  OctreeSnapshot s;
  s.sequence = sequence;
  s.resolution = tree.getResolution();
  s.binary = binary;
  s.id = tree.getTreeType();
  std::ostringstream out(std::ios::binary);
  if (binary)
    tree.writeBinaryData(out);
  else
    tree.writeData(out);
  s.data = out.str();
  return s;
}

namespace {
// OctoMap's binary stream is a pre-order list of 2-byte child masks (2 bits per child; 11 = the
// child has children of its own). The mask read at recursion level `level` describes the nodes at
// depth level + 1, and a depth-16 node (one voxel) has no children, so level <= 15.
bool valid_binary_node(const std::string& data, size_t* pos, int level) {
  if (level > 15 || *pos + 2 > data.size()) return false;
  const auto lo = static_cast<uint8_t>(data[*pos]);
  const auto hi = static_cast<uint8_t>(data[*pos + 1]);
  *pos += 2;
  for (int i = 0; i < 8; ++i) {
    const uint8_t bits = static_cast<uint8_t>(((i < 4 ? lo : hi) >> (2 * (i % 4))) & 3);
    if (bits == 3 && !valid_binary_node(data, pos, level + 1)) return false;
  }
  return true;
}

// OctoMap's full stream is a pre-order list of nodes, each an f32 log-odds and a u8 whose bit i
// says child i follows. `depth` is the node's own depth (root 0, voxels 16).
bool valid_full_node(const std::string& data, size_t* pos, int depth) {
  constexpr size_t kNodeBytes = sizeof(float) + 1;
  if (*pos + kNodeBytes > data.size()) return false;
  float log_odds;
  std::memcpy(&log_odds, data.data() + *pos, sizeof(float));
  const auto children = static_cast<uint8_t>(data[*pos + sizeof(float)]);
  *pos += kNodeBytes;
  if (!std::isfinite(log_odds) || (depth == 16 && children != 0)) return false;
  for (int i = 0; i < 8; ++i)
    if ((children >> i & 1) && !valid_full_node(data, pos, depth + 1)) return false;
  return true;
}
}  // namespace

bool valid_octomap_stream(const std::string& data, size_t begin, bool binary) {
  size_t pos = begin;
  const bool ok = binary ? valid_binary_node(data, &pos, 0) : valid_full_node(data, &pos, 0);
  return ok && pos == data.size();
}

std::unique_ptr<octomap::OcTree> tree_from_snapshot(const OctreeSnapshot& snapshot) {
  if (snapshot.id != "OcTree") throw InputError("snapshot", "id", "unsupported tree type '" + snapshot.id + "'");
  if (!(snapshot.resolution > 0.0) || !std::isfinite(snapshot.resolution))
    throw InputError("snapshot", "resolution", "must be a positive finite number");
  auto tree = std::make_unique<octomap::OcTree>(snapshot.resolution);
  if (snapshot.data.empty()) return tree;
  if (!valid_octomap_stream(snapshot.data, 0, snapshot.binary))
    throw InputError("snapshot", "data",
                     std::string("malformed ") + (snapshot.binary ? "binary" : "full") +
                         " OctoMap stream (bad child bits, depth > 16, non-finite log-odds or wrong length)");
  std::istringstream in(snapshot.data, std::ios::binary);
  if (snapshot.binary)
    tree->readBinaryData(in);
  else
    tree->readData(in);
  if (!in || static_cast<size_t>(in.tellg()) != snapshot.data.size())
    throw InputError("snapshot", "data", "corrupt or truncated OctoMap stream");
  return tree;
}

std::vector<uint8_t> encode_delta(const OctreeDelta& delta) {
  std::vector<uint8_t> out;
  out.reserve(4 + 8 + 8 + 1 + 4 + delta.records.size() * kRecordBytes);
  for (char c : kMagic) out.push_back(static_cast<uint8_t>(c));
  put<uint64_t>(out, delta.sequence);
  put<double>(out, delta.resolution);
  put<uint8_t>(out, delta.requires_snapshot ? 1 : 0);
  put<uint32_t>(out, static_cast<uint32_t>(delta.records.size()));
  for (const LeafRecord& r : delta.records) {
    put<uint16_t>(out, r.key[0]);
    put<uint16_t>(out, r.key[1]);
    put<uint16_t>(out, r.key[2]);
    put<uint8_t>(out, r.depth);
    put<float>(out, r.log_odds);
  }
  return out;
}

OctreeDelta decode_delta(const std::vector<uint8_t>& bytes) {
  if (bytes.size() < 4 || std::memcmp(bytes.data(), kMagic, 4) != 0)
    throw InputError("octree delta", "magic", "not a Kestrel octree delta (expected 'KOD1')");
  Reader r(bytes, 4);
  OctreeDelta d;
  d.sequence = r.get<uint64_t>("sequence");
  d.resolution = r.get<double>("resolution");
  if (!(d.resolution > 0.0) || !std::isfinite(d.resolution))
    throw InputError("octree delta", "resolution", "must be a positive finite number");
  const uint8_t flags = r.get<uint8_t>("flags");
  if (flags > 1) throw InputError("octree delta", "flags", "unknown flag bits");
  d.requires_snapshot = flags & 1;
  const uint32_t count = r.get<uint32_t>("count");
  if (r.remaining() != static_cast<size_t>(count) * kRecordBytes)
    throw InputError("octree delta", "records",
                     "expected " + std::to_string(count) + " records, byte count does not match");
  d.records.resize(count);
  for (uint32_t i = 0; i < count; ++i) {
    LeafRecord& rec = d.records[i];
    rec.key[0] = r.get<uint16_t>("key");
    rec.key[1] = r.get<uint16_t>("key");
    rec.key[2] = r.get<uint16_t>("key");
    rec.depth = r.get<uint8_t>("depth");
    rec.log_odds = r.get<float>("log_odds");
    if (rec.depth > 16) throw InputError("octree delta", "records[" + std::to_string(i) + "].depth", "> 16");
    if (!std::isfinite(rec.log_odds))
      throw InputError("octree delta", "records[" + std::to_string(i) + "].log_odds", "not finite");
  }
  return d;
}

void MapReplica::apply(const OctreeSnapshot& snapshot) {
  tree_ = tree_from_snapshot(snapshot);
  sequence_ = snapshot.sequence;
  state_ = State::kSynced;
}

bool MapReplica::apply(const OctreeDelta& delta) {
  if (state_ != State::kSynced) return false;
  if (delta.sequence <= sequence_) return false;  // stale or duplicate
  if (delta.sequence != sequence_ + 1) {
    ++gaps_;
    state_ = State::kNeedsSnapshot;
    return false;
  }
  if (delta.requires_snapshot) {
    state_ = State::kNeedsSnapshot;
    return false;
  }
  if (delta.resolution != tree_->getResolution())
    throw InputError("octree delta", "resolution", "differs from the replica's tree");
  try {
    apply_leaf_records(*tree_, delta.records);
  } catch (const std::invalid_argument& e) {
    state_ = State::kNeedsSnapshot;
    throw InputError("octree delta", "records", e.what());
  }
  sequence_ = delta.sequence;
  return true;
}

}  // namespace kestrel::octomap_mapper
