// The renderer's bit-level shortcuts agree with the libm functions they replace.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "kestrel/stereo_sim/float_bits.h"

namespace {

template <class Real>
void expect_next_up_matches_nextafter() {
  using L = std::numeric_limits<Real>;
  const Real values[] = {Real(0), -Real(0), L::denorm_min(), -L::denorm_min(), L::min(), -L::min(),
                         Real(1), Real(-1), Real(0.1), Real(60), L::max(), -L::max(), L::infinity(),
                         -L::infinity(), L::epsilon()};
  for (const Real x : values)
    EXPECT_EQ(kestrel::sim::next_up(x), std::nextafter(x, L::infinity())) << x;
  EXPECT_TRUE(std::isnan(kestrel::sim::next_up(L::quiet_NaN())));
  std::mt19937 rng(7);
  std::uniform_real_distribution<Real> any(Real(-1e6), Real(1e6));
  for (int i = 0; i < 10000; ++i) {
    const Real x = any(rng);
    ASSERT_EQ(kestrel::sim::next_up(x), std::nextafter(x, L::infinity())) << x;
  }
}

TEST(FloatBits, NextUpIsNextafterTowardsInfinity) {
  expect_next_up_matches_nextafter<float>();
  expect_next_up_matches_nextafter<double>();
}

TEST(FloatBits, NearestMipLevelIsRoundedLog2Clamped) {
  const int max_level = 9;
  // Powers of two and the rounding boundaries 2^(k + 1/2) on both sides.
  for (int k = 0; k <= 12; ++k) {
    const double p = std::ldexp(1.0, k);
    if (k > 0) {
      EXPECT_EQ(kestrel::sim::nearest_mip_level(p, max_level), std::min(k, max_level)) << p;
    }
    const double boundary = p * std::sqrt(2.0);
    EXPECT_EQ(kestrel::sim::nearest_mip_level(boundary * (1 + 1e-12), max_level), std::min(k + 1, max_level));
    EXPECT_EQ(kestrel::sim::nearest_mip_level(boundary * (1 - 1e-12), max_level), std::min(k, max_level));
  }
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> log_texels(0.0, 12.0);
  for (int i = 0; i < 100000; ++i) {
    const double t = std::exp2(log_texels(rng));
    const double exact = std::log2(t) + 0.5;
    if (std::abs(exact - std::round(exact)) < 1e-9) continue;  // on a boundary: either is right
    ASSERT_EQ(kestrel::sim::nearest_mip_level(t, max_level),
              std::min(static_cast<int>(std::floor(exact)), max_level)) << t;
  }
  EXPECT_EQ(kestrel::sim::nearest_mip_level(std::numeric_limits<double>::infinity(), max_level), max_level);
}

}  // namespace
