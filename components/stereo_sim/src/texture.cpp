#include "kestrel/stereo_sim/texture.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "kestrel/stereo_sim/float_bits.h"

namespace kestrel::sim {

uint32_t hash32(uint32_t x) {
  // lowbias32 (Chris Wellons): good avalanche, fixed across platforms.
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

uint32_t hash_combine(uint32_t a, uint32_t b) { return hash32(a ^ (hash32(b) + 0x9e3779b9U + (a << 6) + (a >> 2))); }

const std::vector<std::string>& texture_pattern_names() {
  static const std::vector<std::string> names{"noise", "bricks", "bark", "foliage", "metal", "uniform"};
  return names;
}

TexturePattern parse_texture_pattern(const std::string& name) {
  const auto& names = texture_pattern_names();
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<TexturePattern>(i);
  throw std::invalid_argument("unknown texture pattern '" + name + "'");
}

namespace {

constexpr int N = Texture::kTextureSize;

double lattice(uint32_t seed, int octave, int ix, int iy) {
  const uint32_t h = hash_combine(hash_combine(seed, static_cast<uint32_t>(octave)),
                                  static_cast<uint32_t>(ix) * 73856093U ^ static_cast<uint32_t>(iy) * 19349663U);
  return (h >> 8) * (1.0 / 16777216.0);
}

double smooth(double t) { return t * t * (3.0 - 2.0 * t); }

/// Periodic value-noise octave: lattice values hashed once per cell corner, then
/// smooth-step interpolated for every texel.
struct NoiseOctave {
  int px = 1, py = 1;
  std::vector<double> lattice_values;
  NoiseOctave(uint32_t seed, int octave, int px_, int py_) : px(px_), py(py_) {
    lattice_values.resize(static_cast<size_t>(px) * py);
    for (int iy = 0; iy < py; ++iy)
      for (int ix = 0; ix < px; ++ix) lattice_values[static_cast<size_t>(iy) * px + ix] = lattice(seed, octave, ix, iy);
  }
  double at(double x, double y) const {
    const double fx = x * px / N, fy = y * py / N;
    const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
    const double tx = smooth(fx - x0), ty = smooth(fy - y0);
    const auto v = [&](int ix, int iy) {
      return lattice_values[static_cast<size_t>(((iy % py) + py) % py) * px + ((ix % px) + px) % px];
    };
    const double a = v(x0, y0) + (v(x0 + 1, y0) - v(x0, y0)) * tx;
    const double b = v(x0, y0 + 1) + (v(x0 + 1, y0 + 1) - v(x0, y0 + 1)) * tx;
    return a + (b - a) * ty;
  }
};

/// Sum of octaves from `first` lattice cells per tile doubling up to N/2, amplitude
/// multiplied by `persistence` per octave; stretch_v < 1 elongates features along v.
class Fractal {
 public:
  Fractal(uint32_t seed, int first, double persistence, double stretch_v) {
    double amp = 1.0;
    int octave = 0;
    for (int p = first; p <= N / 2; p *= 2, ++octave) {
      octaves_.emplace_back(seed, octave, p, std::max(1, static_cast<int>(p * stretch_v)));
      amps_.push_back(amp);
      amp *= persistence;
    }
  }
  double operator()(double x, double y) const {
    double sum = 0.0;
    for (size_t i = 0; i < octaves_.size(); ++i) sum += amps_[i] * octaves_[i].at(x, y);
    return sum;
  }

 private:
  std::vector<NoiseOctave> octaves_;
  std::vector<double> amps_;
};

/// Raw (un-normalised) pattern value of every texel of the tile, row-major.
std::vector<double> raw_tile(const Material& m) {
  const uint32_t s = m.seed;
  std::vector<double> raw(static_cast<size_t>(N) * N, 0.0);
  const auto fill = [&](const Fractal& f, double weight) {
    for (int y = 0; y < N; ++y)
      for (int x = 0; x < N; ++x) raw[static_cast<size_t>(y) * N + x] += weight * f(x, y);
  };
  switch (m.pattern) {
    case TexturePattern::kNoise:
      fill(Fractal(s, 8, 0.95, 1.0), 1.0);
      break;
    case TexturePattern::kBark:
      fill(Fractal(s, 16, 0.95, 0.25), 1.0);
      break;
    case TexturePattern::kFoliage:
      fill(Fractal(s, 16, 1.0, 1.0), 1.0);
      break;
    case TexturePattern::kMetal:
      fill(Fractal(s, 4, 0.85, 1.0), 1.0);
      fill(Fractal(s + 17, 64, 0.9, 0.125), 0.8);
      break;
    case TexturePattern::kBricks: {
      const int brick_h = 16, brick_w = 64, mortar = 2;
      const Fractal grain(s + 5, 32, 0.95, 1.0);
      for (int y = 0; y < N; ++y)
        for (int x = 0; x < N; ++x) {
          const int row = y / brick_h;
          const int shifted = x + (row % 2) * (brick_w / 2);
          const int col = (shifted / brick_w) % (N / brick_w);
          const bool joint = (y % brick_h) < mortar || (shifted % brick_w) < mortar;
          const double tone = lattice(s, 99, col, row);
          const double g = grain(x, y);
          raw[static_cast<size_t>(y) * N + x] = joint ? 0.3 * g : 1.0 + 0.6 * tone + 1.0 * g;
        }
      break;
    }
    case TexturePattern::kUniform:
      break;
  }
  return raw;
}

}  // namespace

Texture::Texture(const Material& m) {
  texels_per_m_ = N / m.tile_m;
  if (m.pattern == TexturePattern::kUniform) {
    uniform_ = true;
    uniform_value_ = static_cast<float>(std::clamp(m.albedo, 0.0, 1.0));
    return;
  }
  const std::vector<double> raw = raw_tile(m);
  double mean = 0.0;
  for (double v : raw) mean += v;
  mean /= raw.size();
  double var = 0.0;
  for (double v : raw) var += (v - mean) * (v - mean);
  const double sd = std::sqrt(var / raw.size()) + 1e-12;
  std::vector<float> level(raw.size());
  for (size_t i = 0; i < raw.size(); ++i) {
    const double z = std::clamp((raw[i] - mean) / sd * 0.5, -1.0, 1.0);
    level[i] = static_cast<float>(std::clamp(m.albedo * (1.0 + m.contrast * z), 0.0, 1.0));
  }
  levels_.push_back(std::move(level));
  for (int size = N / 2; size >= 1; size /= 2) {
    const std::vector<float>& prev = levels_.back();
    const int ps = size * 2;
    std::vector<float> next(static_cast<size_t>(size) * size);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        const size_t a = static_cast<size_t>(2 * y) * ps + 2 * x;
        next[static_cast<size_t>(y) * size + x] = 0.25f * (prev[a] + prev[a + 1] + prev[a + ps] + prev[a + ps + 1]);
      }
    levels_.push_back(std::move(next));
  }
}

float Texture::bilinear(int level, double x, double y) const {
  // Sizes are powers of two: wrap with a mask (two's complement handles negatives).
  const int size = N >> level;
  const long mask = size - 1;
  const std::vector<float>& t = levels_[level];
  const double fx = std::floor(x), fy = std::floor(y);
  const float ax = static_cast<float>(x - fx), ay = static_cast<float>(y - fy);
  const long ix = static_cast<long>(fx), iy = static_cast<long>(fy);
  const size_t x0 = static_cast<size_t>(ix & mask), y0 = static_cast<size_t>(iy & mask);
  const size_t x1 = static_cast<size_t>((ix + 1) & mask), y1 = static_cast<size_t>((iy + 1) & mask);
  const float a = t[y0 * size + x0], b = t[y0 * size + x1];
  const float c = t[y1 * size + x0], d = t[y1 * size + x1];
  const float top = a + (b - a) * ax, bottom = c + (d - c) * ax;
  return top + (bottom - top) * ay;
}

namespace {
// 2^-l, exact: scaling by it equals dividing by 1 << l, without a division per pixel.
constexpr double kInversePowerOfTwo[] = {1.0,       1.0 / 2,    1.0 / 4,    1.0 / 8,     1.0 / 16,    1.0 / 32,
                                         1.0 / 64,  1.0 / 128,  1.0 / 256,  1.0 / 512,   1.0 / 1024,  1.0 / 2048,
                                         1.0 / 4096, 1.0 / 8192, 1.0 / 16384, 1.0 / 32768};
static_assert((1 << (sizeof kInversePowerOfTwo / sizeof kInversePowerOfTwo[0] - 1)) >= Texture::kTextureSize,
              "one entry per mip level");
}  // namespace

float Texture::sample(double u, double v, double footprint_m, bool trilinear) const {
  if (uniform_) return uniform_value_;
  const double texels = footprint_m * texels_per_m_;
  const double x = u * texels_per_m_, y = v * texels_per_m_;
  if (!(texels > 1.0)) return bilinear(0, x - 0.5, y - 0.5);
  const int max_level = static_cast<int>(levels_.size()) - 1;
  if (!trilinear) {
    const int l = nearest_mip_level(texels, max_level);  // no log2 per pixel
    return bilinear(l, x * kInversePowerOfTwo[l] - 0.5, y * kInversePowerOfTwo[l] - 0.5);
  }
  const double lod = std::min(static_cast<double>(std::log2(static_cast<float>(texels))), static_cast<double>(max_level));
  const int l0 = static_cast<int>(lod);
  const int l1 = std::min(l0 + 1, max_level);
  const float w = static_cast<float>(lod - l0);
  const float s0 = bilinear(l0, x / (1 << l0) - 0.5, y / (1 << l0) - 0.5);
  if (w == 0.0f || l1 == l0) return s0;
  const float s1 = bilinear(l1, x / (1 << l1) - 0.5, y / (1 << l1) - 0.5);
  return s0 + (s1 - s0) * w;
}

}  // namespace kestrel::sim
