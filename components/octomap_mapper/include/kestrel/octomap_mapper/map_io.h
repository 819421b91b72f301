// Map files: OctoMap `.bt` (binary: free/occupied only, max-likelihood) and `.ot` (full: every
// node's log-odds), written atomically (temp file in the same directory + fsync + rename + fsync of
// the directory) so a crash never leaves a half-written map behind.
#pragma once

#include <octomap/OcTree.h>

#include <memory>
#include <string>

#include <nlohmann/json.hpp>

namespace kestrel::octomap_mapper {

enum class MapFormat { kBinary, kFull };

/// ".bt" -> kBinary, ".ot" -> kFull; anything else throws kestrel::InputError naming the path.
MapFormat map_format_from_path(const std::string& path);

/// Loads a .bt or .ot file. Throws kestrel::InputError (file, field) for a missing, truncated or
/// corrupt file or a tree type other than OcTree.
std::unique_ptr<octomap::OcTree> load_map(const std::string& path);

/// Saves atomically in the format given by the extension. `.bt` uses OctoMap's const binary writer
/// (the tree is not modified; a tree holding non-max-likelihood values is thresholded on the way
/// out, as OctoMap always does for .bt). Throws std::runtime_error on I/O failure.
void save_map(const octomap::OcTree& tree, const std::string& path);

/// Writes `bytes` to `path` atomically (tmp + fsync + rename + directory fsync).
void write_file_atomically(const std::string& path, const std::string& bytes);

/// The bytes save_map would write.
std::string serialize_map(const octomap::OcTree& tree, MapFormat format);

/// Summary of a map (the `kestrel map info` keys): resolution_m, nodes, leaves, occupied_leaves,
/// free_leaves, occupied_volume_m3, free_volume_m3, bounds_min/max (metres, of all known leaves),
/// memory_bytes (OctoMap's memoryUsage), leaves_per_depth (depth -> leaf count).
nlohmann::json map_info(const octomap::OcTree& tree);

}  // namespace kestrel::octomap_mapper
