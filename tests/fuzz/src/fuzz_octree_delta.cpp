// Fuzz target: map transport decoding (components/octomap_mapper/octree_delta.h).
// First byte selects: even -> decode_delta(bytes) and MapReplica::apply(delta);
// odd -> tree_from_snapshot with binary = (byte & 2), resolution from the next 8 bytes.
// Contract: bad input throws kestrel::InputError / std::invalid_argument only.
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "kestrel/common/error.h"
#include "kestrel/octomap_mapper/octree_delta.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace om = kestrel::octomap_mapper;
  if (size < 1) return 0;
  const uint8_t selector = data[0];
  try {
    if ((selector & 1) == 0) {
      const std::vector<uint8_t> bytes(data + 1, data + size);
      const om::OctreeDelta delta = om::decode_delta(bytes);
      // Re-encoding what decoded must give a decodable buffer.
      (void)om::decode_delta(om::encode_delta(delta));
      if (delta.records.size() <= 4096) {
        om::MapReplica replica;
        om::OctreeSnapshot empty;
        empty.sequence = delta.sequence ? delta.sequence - 1 : 0;
        empty.resolution = delta.resolution;
        try {
          octomap::OcTree tree(delta.resolution > 0.001 && delta.resolution < 100 ? delta.resolution : 0.1);
          empty = om::make_snapshot(tree, empty.sequence);
          replica.apply(empty);
          (void)replica.apply(delta);
        } catch (const kestrel::InputError&) {
        }
      }
    } else {
      if (size < 9) return 0;
      om::OctreeSnapshot snap;
      snap.binary = (selector & 2) != 0;
      std::memcpy(&snap.resolution, data + 1, sizeof(double));
      snap.sequence = selector;
      snap.data.assign(reinterpret_cast<const char*>(data + 9), size - 9);
      auto tree = om::tree_from_snapshot(snap);
      if (tree) (void)tree->size();
    }
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
