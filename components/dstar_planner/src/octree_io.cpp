#include "kestrel/dstar_planner/octree_io.h"

#include <octomap/AbstractOcTree.h>
#include <octomap/OcTree.h>

#include <fstream>

#include "kestrel/common/error.h"

namespace kestrel::planning {

std::unique_ptr<octomap::OcTree> read_octree_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "file", "cannot open");
  in.seekg(0, std::ios::end);
  const auto size = in.tellg();
  in.seekg(0);
  if (size <= 0) throw InputError(path, "file", "empty file");
  const bool binary = path.size() >= 3 && path.compare(path.size() - 3, 3, ".bt") == 0;
  const bool full = path.size() >= 3 && path.compare(path.size() - 3, 3, ".ot") == 0;
  if (!binary && !full) throw InputError(path, "file", "expected a .bt or .ot OctoMap file");
  std::unique_ptr<octomap::OcTree> tree;
  if (binary) {
    tree = std::make_unique<octomap::OcTree>(0.1);
    if (!tree->readBinary(in)) throw InputError(path, "octree", "not a valid binary OctoMap (.bt)");
  } else {
    std::unique_ptr<octomap::AbstractOcTree> t(octomap::AbstractOcTree::read(in));
    if (!t) throw InputError(path, "octree", "not a valid full OctoMap (.ot)");
    auto* oc = dynamic_cast<octomap::OcTree*>(t.get());
    if (!oc) throw InputError(path, "octree", "tree type " + t->getTreeType() + " is not OcTree");
    t.release();
    tree.reset(oc);
  }
  // OctoMap does not report a truncated body; the stream does.
  if (in.fail()) throw InputError(path, "octree", "truncated file (stream ended inside the tree data)");
  if (!(tree->getResolution() > 0) || tree->size() == 0) throw InputError(path, "octree", "empty tree");
  return tree;
}

}  // namespace kestrel::planning
