// Binary voxel frames of the ground-station WebSocket protocol, and the voxel-set bookkeeping
// the server uses to send only changes.
//
// Frame layout (little-endian, 4-byte aligned so a browser can view it as Float32Array):
//   u32 kind (1 = full set: replace everything, 2 = delta)
//   f32 voxel edge length, m
//   u32 generation (GroundServer reset counter; a browser drops frames of an older generation)
//   u32 n_added
//   u32 n_removed
//   f32[3 * n_added]   centres of added voxels, map frame, m
//   f32[3 * n_removed] centres of removed voxels (bit-identical to the values sent when added)
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

namespace kestrel::ground {

enum class VoxelFrame : uint32_t { kFull = 1, kDelta = 2 };
constexpr size_t kVoxelFrameHeaderBytes = 20;

/// Occupied voxels keyed by their quantised centre (half-voxel grid, so centres on either
/// integer or half-integer multiples of the voxel size get distinct, stable keys).
using VoxelSet = std::unordered_map<uint64_t, std::array<float, 3>>;

uint64_t voxel_key(const std::array<float, 3>& centre, double voxel_size);
VoxelSet make_voxel_set(const std::vector<std::array<float, 3>>& centres, double voxel_size);
/// Voxels in `next` not in `prev` (added) and in `prev` not in `next` (removed, with prev's coordinates).
void diff_voxel_sets(const VoxelSet& prev, const VoxelSet& next, std::vector<std::array<float, 3>>* added,
                     std::vector<std::array<float, 3>>* removed);
/// Applies a delta to `set`; reports the entries that actually changed it.
void apply_voxel_delta(VoxelSet& set, double voxel_size, const std::vector<std::array<float, 3>>& added,
                       const std::vector<std::array<float, 3>>& removed, std::vector<std::array<float, 3>>* really_added,
                       std::vector<std::array<float, 3>>* really_removed);

std::string encode_voxel_frame(VoxelFrame kind, float voxel_size, uint64_t generation,
                               const std::vector<std::array<float, 3>>& added,
                               const std::vector<std::array<float, 3>>& removed);

struct DecodedVoxelFrame {
  VoxelFrame kind = VoxelFrame::kFull;
  float voxel_size = 0;
  uint32_t generation = 0;
  std::vector<std::array<float, 3>> added, removed;
};
/// Throws std::invalid_argument on a malformed frame (short, counts not matching the length).
DecodedVoxelFrame decode_voxel_frame(const std::string& bytes);

}  // namespace kestrel::ground
