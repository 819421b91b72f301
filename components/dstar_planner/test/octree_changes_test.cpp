#include <gtest/gtest.h>

#include <octomap/OcTree.h>

#include <set>
#include <tuple>

#include "kestrel/common/error.h"
#include "kestrel/dstar_planner/octree_changes.h"

namespace kestrel::planning {
namespace {

using Cell = std::tuple<int, int, int>;

// A pruned node expands to exactly the voxels it replaced, each at the node's value.
TEST(OctreeChanges, PrunedNodesExpandToTheVoxelsOfTheirCube) {
  const double res = 0.2;
  octomap::OcTree tree(res);
  std::set<Cell> expected;
  // A 4x4x4-voxel cube aligned to a depth-14 node, all occupied (prunes to one node), plus a voxel.
  const octomap::OcTreeKey base = tree.coordToKey(1.7, -3.1, 0.9);
  const uint16_t b0 = base[0] & ~3, b1 = base[1] & ~3, b2 = base[2] & ~3;
  for (int dz = 0; dz < 4; ++dz)
    for (int dy = 0; dy < 4; ++dy)
      for (int dx = 0; dx < 4; ++dx) {
        const octomap::OcTreeKey k(uint16_t(b0 + dx), uint16_t(b1 + dy), uint16_t(b2 + dz));
        tree.setNodeValue(k, 2.0f);
        const octomap::point3d p = tree.keyToCoord(k);
        const CellChange c = CellChange::from_point({p.x(), p.y(), p.z()}, res, 1.f);
        expected.insert({c.map_index.x, c.map_index.y, c.map_index.z});
      }
  const octomap::OcTreeKey lone = tree.coordToKey(-5.3, 2.2, 4.1);
  tree.setNodeValue(lone, -1.0f);
  tree.prune();
  std::vector<CellChange> changes;
  int pruned = 0;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (it.getDepth() < 16) ++pruned;
    const octomap::OcTreeKey k = it.getKey();
    append_node_changes(k[0], k[1], k[2], int(it.getDepth()), it->getLogOdds(), &changes);
  }
  EXPECT_GE(pruned, 1) << "the cube must have been pruned for this test to mean anything";
  ASSERT_EQ(changes.size(), expected.size() + 1);
  std::set<Cell> got;
  for (const auto& c : changes) {
    const Cell cell{c.map_index.x, c.map_index.y, c.map_index.z};
    if (cell == Cell{int(lone[0]) - 32768, int(lone[1]) - 32768, int(lone[2]) - 32768}) {
      EXPECT_NEAR(c.cost, occupancy_cost(-1.0f), 1e-6);
      continue;
    }
    EXPECT_NEAR(c.cost, occupancy_cost(2.0f), 1e-6);
    got.insert(cell);
  }
  EXPECT_EQ(got, expected);
}

TEST(OctreeChanges, RejectsHugeNodesAndNonFiniteValues) {
  std::vector<CellChange> out;
  EXPECT_THROW(append_node_changes(32768, 32768, 32768, kMinExpandDepth - 1, 1.f, &out), InputError);
  EXPECT_THROW(append_node_changes(32768, 32768, 32768, 17, 1.f, &out), InputError);
  EXPECT_THROW(append_node_changes(32768, 32768, 32768, 16, std::nanf(""), &out), InputError);
  EXPECT_TRUE(out.empty());
  EXPECT_NEAR(occupancy_cost(0.f), 0.5f, 1e-7);
}

}  // namespace
}  // namespace kestrel::planning
