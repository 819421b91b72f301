// IEEE-754 bit-level helpers of the renderer's inner loops, where the libm calls they replace
// (std::nextafter, std::log2) cost a few percent of a frame. Exact, tested against libm.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>

namespace kestrel::sim {

namespace detail {
template <class Real, class Bits>
inline Real next_up(Real x) {
  static_assert(sizeof(Real) == sizeof(Bits), "bit pattern size");
  if (!(x < std::numeric_limits<Real>::infinity())) return x;  // +inf, NaN
  if (x == Real(0)) return std::numeric_limits<Real>::denorm_min();
  Bits b;
  std::memcpy(&b, &x, sizeof b);
  b = x > Real(0) ? b + 1 : b - 1;
  std::memcpy(&x, &b, sizeof b);
  return x;
}
}  // namespace detail

/// std::nextafter(x, +inf): the next representable value above x (+inf and NaN unchanged).
inline float next_up(float x) { return detail::next_up<float, uint32_t>(x); }
inline double next_up(double x) { return detail::next_up<double, uint64_t>(x); }

/// round(log2(texels)) clamped to [0, max_level], for texels > 1: the binary exponent of
/// texels * sqrt(2) (floor(log2 t + 1/2)), read from its bits. +inf clamps to max_level.
inline int nearest_mip_level(double texels, int max_level) {
  const double scaled = texels * 1.41421356237309504880;
  uint64_t bits;
  std::memcpy(&bits, &scaled, sizeof bits);
  const int exponent = static_cast<int>((bits >> 52) & 0x7ff) - 1023;
  return std::clamp(exponent, 0, max_level);
}

}  // namespace kestrel::sim
