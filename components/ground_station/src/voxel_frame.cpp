// Voxel set diffing and the binary voxel frame codec.
#include "kestrel/ground_station/voxel_frame.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace kestrel::ground {

namespace {
void put_u32(std::string& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
void put_f32(std::string& out, float f) {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(out, v);
}
uint32_t get_u32(const std::string& in, size_t at) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(static_cast<uint8_t>(in[at + i])) << (8 * i);
  return v;
}
float get_f32(const std::string& in, size_t at) {
  const uint32_t v = get_u32(in, at);
  float f;
  std::memcpy(&f, &v, 4);
  return f;
}
}  // namespace

uint64_t voxel_key(const std::array<float, 3>& c, double voxel_size) {
  uint64_t key = 0;
  for (int i = 0; i < 3; ++i) {
    const int64_t q = std::llround(2.0 * static_cast<double>(c[i]) / voxel_size) + (int64_t{1} << 20);
    key = (key << 21) | (static_cast<uint64_t>(q) & ((uint64_t{1} << 21) - 1));
  }
  return key;
}

VoxelSet make_voxel_set(const std::vector<std::array<float, 3>>& centres, double voxel_size) {
  VoxelSet set;
  set.reserve(centres.size());
  for (const auto& c : centres)
    if (std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2])) set.emplace(voxel_key(c, voxel_size), c);
  return set;
}

void diff_voxel_sets(const VoxelSet& prev, const VoxelSet& next, std::vector<std::array<float, 3>>* added,
                     std::vector<std::array<float, 3>>* removed) {
  for (const auto& [k, c] : next)
    if (!prev.count(k)) added->push_back(c);
  for (const auto& [k, c] : prev)
    if (!next.count(k)) removed->push_back(c);
}

void apply_voxel_delta(VoxelSet& set, double voxel_size, const std::vector<std::array<float, 3>>& added,
                       const std::vector<std::array<float, 3>>& removed, std::vector<std::array<float, 3>>* really_added,
                       std::vector<std::array<float, 3>>* really_removed) {
  for (const auto& c : removed) {
    auto it = set.find(voxel_key(c, voxel_size));
    if (it == set.end()) continue;
    really_removed->push_back(it->second);
    set.erase(it);
  }
  for (const auto& c : added) {
    if (!(std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]))) continue;
    if (set.emplace(voxel_key(c, voxel_size), c).second) really_added->push_back(c);
  }
}

std::string encode_voxel_frame(VoxelFrame kind, float voxel_size, uint64_t generation,
                               const std::vector<std::array<float, 3>>& added,
                               const std::vector<std::array<float, 3>>& removed) {
  std::string out;
  out.reserve(kVoxelFrameHeaderBytes + 12 * (added.size() + removed.size()));
  put_u32(out, static_cast<uint32_t>(kind));
  put_f32(out, voxel_size);
  put_u32(out, static_cast<uint32_t>(generation));
  put_u32(out, static_cast<uint32_t>(added.size()));
  put_u32(out, static_cast<uint32_t>(removed.size()));
  for (const auto* list : {&added, &removed})
    for (const auto& c : *list)
      for (float v : c) put_f32(out, v);
  return out;
}

DecodedVoxelFrame decode_voxel_frame(const std::string& bytes) {
  if (bytes.size() < kVoxelFrameHeaderBytes) throw std::invalid_argument("voxel frame shorter than its header");
  DecodedVoxelFrame f;
  const uint32_t kind = get_u32(bytes, 0);
  if (kind != 1 && kind != 2) throw std::invalid_argument("voxel frame: unknown kind " + std::to_string(kind));
  f.kind = static_cast<VoxelFrame>(kind);
  f.voxel_size = get_f32(bytes, 4);
  f.generation = get_u32(bytes, 8);
  const uint64_t na = get_u32(bytes, 12), nr = get_u32(bytes, 16);
  if (bytes.size() != kVoxelFrameHeaderBytes + 12 * (na + nr))
    throw std::invalid_argument("voxel frame: length does not match its counts");
  size_t at = kVoxelFrameHeaderBytes;
  for (auto* list : {&f.added, &f.removed}) {
    const uint64_t n = list == &f.added ? na : nr;
    for (uint64_t i = 0; i < n; ++i, at += 12) list->push_back({get_f32(bytes, at), get_f32(bytes, at + 4), get_f32(bytes, at + 8)});
  }
  return f;
}

}  // namespace kestrel::ground
