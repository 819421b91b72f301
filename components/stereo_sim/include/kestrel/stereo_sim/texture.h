// Deterministic procedural surface textures.
//
// Each material owns one periodic texture tile of kTextureSize^2 texels covering
// `tile_m` x `tile_m` metres of surface (surface coordinates come from the primitive's
// uv, see primitives.h), generated once from the material's seed, plus a mip pyramid so
// distant surfaces are filtered instead of aliasing. Patterns:
//   noise     multi-octave value noise (ground, generic surfaces)
//   bricks    staggered bricks with mortar joints and per-brick tone (buildings, walls)
//   bark      value noise stretched along v (tree trunks, poles)
//   foliage   high-frequency, high-contrast noise (tree crowns)
//   metal     coarse blotches plus fine streaks (iron structure)
//   uniform   a constant value: the deliberately textureless material
// Values are reflectances in [0, 1].
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace kestrel::sim {

enum class TexturePattern { kNoise, kBricks, kBark, kFoliage, kMetal, kUniform };

/// Parses "noise", "bricks", "bark", "foliage", "metal", "uniform"; throws std::invalid_argument.
TexturePattern parse_texture_pattern(const std::string& name);
const std::vector<std::string>& texture_pattern_names();

struct Material {
  std::string name;
  TexturePattern pattern = TexturePattern::kNoise;
  double albedo = 0.5;     ///< mean reflectance [0, 1]
  double contrast = 0.6;   ///< peak-to-peak texture amplitude relative to albedo [0, 1]
  double tile_m = 4.0;     ///< metres covered by one texture tile
  Eigen::Vector3d color{1.0, 1.0, 1.0};  ///< rgb tint (rgb8 output only), each [0, 1]
  uint32_t seed = 1;
};

class Texture {
 public:
  static constexpr int kTextureSize = 512;
  explicit Texture(const Material& material);
  /// Reflectance at surface coordinates uv (metres), filtered for a pixel footprint of
  /// `footprint_m` metres on the surface: bilinear in the nearest mip level, or trilinear
  /// (blend of the two nearest levels, twice the memory traffic) when `trilinear`.
  float sample(double u, double v, double footprint_m, bool trilinear = false) const;
  bool uniform() const { return uniform_; }

 private:
  float bilinear(int level, double x, double y) const;
  std::vector<std::vector<float>> levels_;  // level 0 = kTextureSize^2, then halves
  double texels_per_m_ = 1.0;
  bool uniform_ = false;
  float uniform_value_ = 0.5f;
};

/// 32-bit integer hash (deterministic across platforms).
uint32_t hash32(uint32_t x);
uint32_t hash_combine(uint32_t a, uint32_t b);

}  // namespace kestrel::sim
