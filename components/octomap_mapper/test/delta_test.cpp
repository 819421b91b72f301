// Octree deltas and snapshots: a replica fed by them is exactly the mapper's tree; a dropped delta
// is detected by the sequence gap and healed by the next snapshot.
#include "kestrel/octomap_mapper/octree_delta.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "kestrel/common/error.h"
#include "kestrel/octomap_mapper/mapper.h"
#include "test_util.h"

namespace kestrel::octomap_mapper {
namespace {

struct Frames {
  std::vector<DepthFrame> frames;
  std::vector<Eigen::Isometry3d> poses;
};

Frames room_frames(int n, int stride) {
  Frames f;
  const SyntheticScene scene = SyntheticScene::room();
  PinholeCamera cam;
  cam.stride = stride;
  cam.disparity_sigma = 0.3;
  f.poses = testing::room_trajectory(n);
  for (int i = 0; i < n; ++i) f.frames.push_back(scene.render(cam, f.poses[i], 100 + i));
  return f;
}

TEST(OctreeDelta, ReplicaFollowsMapperExactlyThroughEncodedDeltas) {
  const Frames f = room_frames(8, 4);
  Mapper mapper;  // default options: dynamic clearing on, so deltas also carry non-OctoMap updates
  MapReplica replica;
  EXPECT_EQ(replica.state(), MapReplica::State::kNeedsSnapshot);
  replica.apply(mapper.snapshot());
  ASSERT_EQ(replica.state(), MapReplica::State::kSynced);
  size_t pruned_records = 0;
  for (size_t i = 0; i < f.frames.size(); ++i) {
    const InsertResult r = mapper.insert(f.frames[i].points, f.frames[i].free_rays, f.poses[i]);
    ASSERT_FALSE(r.delta.records.empty());
    for (const auto& rec : r.delta.records) pruned_records += rec.depth < 16;
    const OctreeDelta decoded = decode_delta(encode_delta(r.delta));
    ASSERT_TRUE(replica.apply(decoded));
    std::string why;
    ASSERT_TRUE(trees_identical(mapper.tree(), *replica.tree(), &why)) << "frame " << i << ": " << why;
  }
  EXPECT_EQ(replica.sequence(), mapper.sequence());
  EXPECT_GT(pruned_records, 0u);
}

TEST(OctreeDelta, DroppedDeltaIsDetectedAndHealedBySnapshot) {
  const Frames f = room_frames(6, 4);
  Mapper mapper;
  MapReplica replica;
  replica.apply(mapper.snapshot());
  std::vector<OctreeDelta> deltas;
  for (size_t i = 0; i < f.frames.size(); ++i)
    deltas.push_back(mapper.insert(f.frames[i].points, f.frames[i].free_rays, f.poses[i]).delta);
  ASSERT_TRUE(replica.apply(deltas[0]));
  ASSERT_TRUE(replica.apply(deltas[1]));
  EXPECT_FALSE(replica.apply(deltas[1]));  // duplicate ignored, still synced
  EXPECT_EQ(replica.state(), MapReplica::State::kSynced);
  // deltas[2] lost
  EXPECT_FALSE(replica.apply(deltas[3]));
  EXPECT_EQ(replica.state(), MapReplica::State::kNeedsSnapshot);
  EXPECT_EQ(replica.gaps_detected(), 1u);
  EXPECT_FALSE(replica.apply(deltas[4]));
  std::string why;
  EXPECT_FALSE(trees_identical(mapper.tree(), *replica.tree(), &why));
  // Snapshot of the current state heals it; later deltas apply again.
  replica.apply(mapper.snapshot());
  EXPECT_EQ(replica.state(), MapReplica::State::kSynced);
  ASSERT_TRUE(trees_identical(mapper.tree(), *replica.tree(), &why)) << why;
  const DepthFrame extra = f.frames[0];
  const OctreeDelta next = mapper.insert(extra.points, extra.free_rays, f.poses[0]).delta;
  ASSERT_TRUE(replica.apply(next));
  ASSERT_TRUE(trees_identical(mapper.tree(), *replica.tree(), &why)) << why;
}

TEST(OctreeDelta, ClearNeedsSnapshot) {
  const Frames f = room_frames(2, 8);
  Mapper mapper;
  MapReplica replica;
  replica.apply(mapper.snapshot());
  ASSERT_TRUE(replica.apply(mapper.insert(f.frames[0].points, f.frames[0].free_rays, f.poses[0]).delta));
  const OctreeDelta reset = mapper.clear();
  EXPECT_TRUE(reset.requires_snapshot);
  EXPECT_FALSE(replica.apply(decode_delta(encode_delta(reset))));
  EXPECT_EQ(replica.state(), MapReplica::State::kNeedsSnapshot);
  replica.apply(mapper.snapshot());
  EXPECT_EQ(replica.tree()->size(), 0u);
}

TEST(OctreeDelta, BinarySnapshotKeepsOccupancyButNotLogOdds) {
  const Frames f = room_frames(2, 4);
  Mapper mapper;
  for (size_t i = 0; i < f.frames.size(); ++i) mapper.insert(f.frames[i].points, f.frames[i].free_rays, f.poses[i]);
  const OctreeSnapshot bin = mapper.snapshot(true);
  const OctreeSnapshot full = mapper.snapshot(false);
  EXPECT_LT(bin.data.size(), full.data.size());
  auto tree = tree_from_snapshot(bin);
  size_t checked = 0;
  for (auto it = mapper.tree().begin_leafs(); it != mapper.tree().end_leafs(); ++it, ++checked) {
    const octomap::OcTreeNode* n = tree->search(it.getKey(), it.getDepth());
    ASSERT_NE(n, nullptr);
    ASSERT_EQ(tree->isNodeOccupied(n), mapper.tree().isNodeOccupied(*it));
  }
  EXPECT_GT(checked, 1000u);
}

TEST(OctreeDelta, CorruptBytesAreInputErrors) {
  OctreeDelta d;
  d.sequence = 5;
  d.records.push_back({octomap::OcTreeKey(1, 2, 3), 16, 0.5f});
  std::vector<uint8_t> bytes = encode_delta(d);
  EXPECT_EQ(decode_delta(bytes).records.size(), 1u);
  std::vector<uint8_t> truncated(bytes.begin(), bytes.end() - 3);
  EXPECT_THROW(decode_delta(truncated), InputError);
  std::vector<uint8_t> bad_magic = bytes;
  bad_magic[0] = 'X';
  EXPECT_THROW(decode_delta(bad_magic), InputError);
  std::vector<uint8_t> nan_value = bytes;
  const float nan = std::nanf("");
  std::memcpy(nan_value.data() + nan_value.size() - 4, &nan, 4);
  EXPECT_THROW(decode_delta(nan_value), InputError);
  std::vector<uint8_t> deep = bytes;
  deep[deep.size() - 5] = 17;
  EXPECT_THROW(decode_delta(deep), InputError);
  OctreeSnapshot s;
  s.data = "garbage that is not an octree";
  EXPECT_THROW(tree_from_snapshot(s), InputError);
}

// Regression (ASan stack-overflow in CorruptBytesAreInputErrors): OctoMap's readers recurse on
// whatever child bits they read, and past the end of a stream those bits are an uninitialised
// byte. The streams are now checked first: one voxel (16 levels) is fine, a 17th level, a
// truncated stream, trailing bytes and a NaN log-odds are InputErrors.
TEST(OctreeDelta, MalformedOctoMapStreamsAreRejectedBeforeOctoMapReadsThem) {
  octomap::OcTree tree(0.1);
  tree.updateNode(octomap::point3d(0.55f, -0.25f, 1.05f), true);
  const OctreeSnapshot full = make_snapshot(tree, 1, false);
  const OctreeSnapshot bin = make_snapshot(tree, 1, true);
  ASSERT_EQ(full.data.size(), 17u * 5u);  // root + 16 levels, {f32, u8} each
  ASSERT_EQ(bin.data.size(), 16u * 2u);   // one child mask per inner node
  EXPECT_TRUE(valid_octomap_stream(full.data, 0, false));
  EXPECT_TRUE(valid_octomap_stream(bin.data, 0, true));
  EXPECT_EQ(tree_from_snapshot(full)->getNumLeafNodes(), 1u);
  EXPECT_EQ(tree_from_snapshot(bin)->getNumLeafNodes(), 1u);

  auto rejected = [](const OctreeSnapshot& s, const std::string& what) {
    EXPECT_FALSE(valid_octomap_stream(s.data, 0, s.binary)) << what;
    EXPECT_THROW(tree_from_snapshot(s), InputError) << what;
  };
  OctreeSnapshot deeper = full;  // the voxel gets a child 0: depth 17
  deeper.data.back() = 1;
  deeper.data += std::string(5, '\0');
  rejected(deeper, "full, 17 levels");
  OctreeSnapshot deeper_bin = bin;  // the voxel's 2 mask bits become 11 "has children"
  const size_t last = bin.data.size() - 2;
  for (size_t b = last; b < bin.data.size(); ++b)
    for (int i = 0; i < 4; ++i)
      if ((static_cast<uint8_t>(bin.data[b]) >> (2 * i) & 3) != 0) deeper_bin.data[b] |= static_cast<char>(3 << (2 * i));
  deeper_bin.data += std::string("\x01\x00", 2);
  rejected(deeper_bin, "binary, 17 levels");
  for (const OctreeSnapshot* s : {&full, &bin}) {
    OctreeSnapshot cut = *s;
    cut.data.pop_back();
    rejected(cut, "truncated");
    OctreeSnapshot trailing = *s;
    trailing.data.push_back('\0');
    rejected(trailing, "trailing byte");
  }
  OctreeSnapshot nan_value = full;
  const float nan = std::nanf("");
  std::memcpy(&nan_value.data[5 * 7], &nan, sizeof(nan));
  rejected(nan_value, "NaN log-odds");
}

TEST(OctreeDelta, OverlappingRecordsRejected) {
  octomap::OcTree tree(0.1);
  const octomap::OcTreeKey k(32768, 32768, 32768);
  std::vector<LeafRecord> records{{k, 16, 1.0f}, {k, 14, -1.0f}};
  EXPECT_THROW(apply_leaf_records(tree, records), std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::octomap_mapper
