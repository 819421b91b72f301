// Reading OctoMap files for the planner CLI and benchmarks.
#pragma once

#include <memory>
#include <string>

namespace octomap {
class OcTree;
}

namespace kestrel::planning {

/// Reads a `.bt` (binary, max-likelihood) or `.ot` (full, must hold an OcTree) file.
/// Throws kestrel::InputError naming the file for a missing, corrupt or truncated file.
std::unique_ptr<octomap::OcTree> read_octree_file(const std::string& path);

}  // namespace kestrel::planning
