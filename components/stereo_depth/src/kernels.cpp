#include "kernels.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#if defined(__SSE2__)
#include <emmintrin.h>
#define KESTREL_STEREO_SSE2 1
#if defined(__GNUC__)
#include <immintrin.h>
#define KESTREL_STEREO_AVX2 1
#endif
#endif

namespace kestrel::stereo::detail {

Isa choose_isa(bool force_scalar) {
  if (force_scalar) return Isa::kScalar;
#if defined(KESTREL_STEREO_AVX2)
  if (__builtin_cpu_supports("avx2")) return Isa::kAvx2;
#endif
#if defined(KESTREL_STEREO_SSE2)
  return Isa::kSse2;
#else
  return Isa::kScalar;
#endif
}

std::string isa_name(Isa isa) {
  switch (isa) {
    case Isa::kAvx2: return "avx2";
    case Isa::kSse2: return "sse2";
    case Isa::kNeon: return "neon";
    default: return "scalar";
  }
}

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

inline uint8_t absdiff8(uint8_t a, uint8_t b) { return a > b ? a - b : b - a; }
inline uint8_t sat_add8(int a, int b) { return static_cast<uint8_t>(std::min(255, a + b)); }

// ---------------------------------------------------------------- scalar kernels
void accumulate_absdiff_scalar(const uint8_t* left, const uint8_t* rrev, int W, int D, int min_d, bool sub,
                               uint16_t* colsum) {
  for (int x = 0; x < W; ++x) {
    const uint8_t l = left[x];
    const uint8_t* r = rrev + (W - 1 - x + min_d);
    uint16_t* cs = colsum + static_cast<size_t>(x) * D;
    if (sub) {
      for (int k = 0; k < D; ++k) cs[k] = static_cast<uint16_t>(cs[k] - absdiff8(l, r[k]));
    } else {
      for (int k = 0; k < D; ++k) cs[k] = static_cast<uint16_t>(cs[k] + absdiff8(l, r[k]));
    }
  }
}

void accumulate_sqdiff_scalar(const uint8_t* left, const uint8_t* rrev, int W, int D, int min_d, bool sub,
                              int32_t* colsum) {
  for (int x = 0; x < W; ++x) {
    const int l = left[x];
    const uint8_t* r = rrev + (W - 1 - x + min_d);
    int32_t* cs = colsum + static_cast<size_t>(x) * D;
    const int sign = sub ? -1 : 1;
    for (int k = 0; k < D; ++k) {
      const int d = l - r[k];
      cs[k] += sign * d * d;
    }
  }
}

template <typename T>
void box_filter_row_scalar(const T* colsum, int W, int D, int r, T* out) {
  if (W < 2 * r + 1) return;
  T* o = out + static_cast<size_t>(r) * D;
  for (int k = 0; k < D; ++k) o[k] = 0;
  for (int i = 0; i <= 2 * r; ++i)
    for (int k = 0; k < D; ++k) o[k] = static_cast<T>(o[k] + colsum[static_cast<size_t>(i) * D + k]);
  for (int x = r + 1; x < W - r; ++x) {
    const T* add = colsum + static_cast<size_t>(x + r) * D;
    const T* subv = colsum + static_cast<size_t>(x - r - 1) * D;
    const T* prev = out + static_cast<size_t>(x - 1) * D;
    T* cur = out + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; ++k) cur[k] = static_cast<T>(prev[k] + add[k] - subv[k]);
  }
}

inline int popcount8(uint8_t v) { return __builtin_popcount(v); }

void census_cost_fixup(int W, int D, int min_d, uint8_t invalid, uint8_t* cost) {
  // Candidates whose right pixel falls left of the image get the maximal cost.
  for (int x = 0; x < std::min(W, min_d + D); ++x) {
    const int kmax = x - min_d;  // largest valid k
    for (int k = std::max(0, kmax + 1); k < D; ++k) cost[static_cast<size_t>(x) * D + k] = invalid;
  }
}

void census_cost_row_scalar(const uint8_t* const lp[4], const uint8_t* const rp[4], int W, int D, int min_d,
                            uint8_t* cost) {
  for (int x = 0; x < W; ++x) {
    const int j0 = W - 1 - x + min_d;
    uint8_t* c = cost + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; ++k) {
      int s = 0;
      for (int p = 0; p < 4; ++p) s += popcount8(static_cast<uint8_t>(lp[p][x] ^ rp[p][j0 + k]));
      c[k] = static_cast<uint8_t>(s);
    }
  }
}

void bt_cost_row_scalar(const uint8_t* left, const uint8_t* lmin, const uint8_t* lmax, const uint8_t* rrev,
                        const uint8_t* rmin, const uint8_t* rmax, int W, int D, int min_d, uint8_t* cost) {
  for (int x = 0; x < W; ++x) {
    const int j0 = W - 1 - x + min_d;
    const int il = left[x], ilmin = lmin[x], ilmax = lmax[x];
    uint8_t* c = cost + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; ++k) {
      const int ir = rrev[j0 + k], irmin = rmin[j0 + k], irmax = rmax[j0 + k];
      const int a = std::max({0, il - irmax, irmin - il});
      const int b = std::max({0, ir - ilmax, ilmin - ir});
      c[k] = static_cast<uint8_t>(std::min({a, b, 63}));
    }
  }
}

uint8_t sgm_path_step_scalar(const uint8_t* c, const uint8_t* lp, uint8_t min_lp, uint8_t* lr, int D, int P1,
                             int P2, uint16_t* sum, bool init, uint8_t* out8) {
  const int cap = min_lp + P2;
  uint8_t mn = 255;
  for (int k = 0; k < D; ++k) {
    int t = std::min<int>(lp[k], std::min(sat_add8(lp[k - 1], P1), sat_add8(lp[k + 1], P1)));
    t = std::min(t, cap) - min_lp;
    const uint8_t v = static_cast<uint8_t>(c[k] + t);
    lr[k] = v;
    if (out8) out8[k] = v;
    mn = std::min(mn, v);
    if (sum) sum[k] = static_cast<uint16_t>((init ? 0 : sum[k]) + v);
  }
  return mn;
}

// Census pairs of the centre-symmetric 9x7 window: one of each mirrored pair.
struct Pair {
  int dy, dx;
};
std::vector<Pair> census_pairs() {
  std::vector<Pair> pairs;
  for (int dy = -3; dy <= 3; ++dy)
    for (int dx = -4; dx <= 4; ++dx)
      if (dy < 0 || (dy == 0 && dx < 0)) pairs.push_back({dy, dx});
  return pairs;  // 31 pairs
}

// Selection of one pixel, shared by all paths so rounding is identical.
// 16-bit costs: threshold clamped to 65534 so the SIMD paths can mark excluded candidates 0xFFFF.
inline int64_t u16_threshold(int64_t best, int u) { return std::min<int64_t>(65534, best * (100 + u) / 100); }

template <typename T>
bool ambiguous(T c, T best, int u) {
  if constexpr (std::is_same_v<T, uint16_t>) {
    return c <= u16_threshold(best, u);
  } else if constexpr (std::is_floating_point_v<T>) {
    return c * 100 <= best * static_cast<T>(100 + u);
  } else {
    return static_cast<int64_t>(c) * 100 <= static_cast<int64_t>(best) * (100 + u);
  }
}

template <typename T>
float refine(const T* c, int bk, int kmax, bool subpixel) {
  if (!subpixel || bk <= 0 || bk >= kmax) return 0.0f;
  const double cm = static_cast<double>(c[bk - 1]), c0 = static_cast<double>(c[bk]),
               cp = static_cast<double>(c[bk + 1]);
  const double denom = cm + cp - 2.0 * c0;
  if (denom <= 0) return 0.0f;
  return static_cast<float>((cm - cp) / (2.0 * denom));
}

template <typename T>
void select_pixel_scalar(const T* c, int x, int kmax, const SelectParams& p, T* rcost, int16_t* rdisp,
                         float* out, int16_t* best_out) {
  T best = c[0];
  int bk = 0;
  for (int k = 1; k <= kmax; ++k)
    if (c[k] < best) {
      best = c[k];
      bk = k;
    }
  if (p.lr_check) {
    T* rc = rcost + (p.W - 1 - x + p.min_d);
    int16_t* rd = rdisp + (p.W - 1 - x + p.min_d);
    for (int k = 0; k <= kmax; ++k)
      if (c[k] < rc[k]) {
        rc[k] = c[k];
        rd[k] = static_cast<int16_t>(p.min_d + k);
      }
  }
  if (p.uniqueness > 0) {
    for (int k = 0; k <= kmax; ++k)
      if ((k < bk - 1 || k > bk + 1) && ambiguous(c[k], best, p.uniqueness)) return;
  }
  best_out[x] = static_cast<int16_t>(p.min_d + bk);
  out[x] = static_cast<float>(p.min_d + bk) + refine(c, bk, kmax, p.subpixel);
}

template <typename T>
void finish_lr(const SelectParams& p, const int16_t* rdisp, const int16_t* best, float* out) {
  if (!p.lr_check) return;
  for (int x = p.x_begin; x < p.x_end; ++x) {
    if (best[x] < 0) continue;
    const int xr = x - best[x];
    const int dr = rdisp[p.W - 1 - xr];
    if (dr < 0 || std::abs(dr - best[x]) > p.lr_max_diff) out[x] = kNaN;
  }
}

template <typename T>
void prepare_select(const SelectParams& p, std::vector<T>* rcost, SelectScratch* s, float* out) {
  const size_t rn = static_cast<size_t>(p.W + p.min_d + p.D + 16);
  rcost->assign(rn, std::numeric_limits<T>::max());
  s->rdisp.assign(rn, -1);
  s->best.assign(p.W, -1);
  std::fill(out, out + p.W, kNaN);
}

template <typename T>
void select_row_scalar(const T* cost, const SelectParams& p, float* out, std::vector<T>* rcost, SelectScratch* s) {
  prepare_select(p, rcost, s, out);
  for (int x = p.x_begin; x < p.x_end; ++x) {
    const int kmax = std::min(p.D - 1, x - p.margin - p.min_d);
    if (kmax < 0) continue;
    select_pixel_scalar(cost + static_cast<size_t>(x) * p.D, x, kmax, p, rcost->data(), s->rdisp.data(), out,
                        s->best.data());
  }
  finish_lr<T>(p, s->rdisp.data(), s->best.data(), out);
}


template <typename Step>
inline void path_row_generic(const PathRowArgs& a, Step step) {
  const int D = a.D, S = a.stride;
  if (!a.horizontal) {
    for (int x = 0; x < a.W; ++x) {
      const int ps = x - a.dx + 1;
      const size_t xo = static_cast<size_t>(x) * D;
      a.cur_min[x + 1] = step(a.cost + xo, a.prev + static_cast<size_t>(ps) * S + 16, a.prev_min[ps],
                              a.cur + static_cast<size_t>(x + 1) * S + 16, a.sum ? a.sum + xo : nullptr,
                              a.out8 ? a.out8 + xo : nullptr);
    }
    return;
  }
  int ps = 0, cs = 1;
  for (int n = 0; n < a.W; ++n) {
    const int x = a.dx < 0 ? a.W - 1 - n : n;
    const size_t xo = static_cast<size_t>(x) * D;
    a.cur_min[cs] = step(a.cost + xo, a.cur + static_cast<size_t>(ps) * S + 16, a.cur_min[ps],
                         a.cur + static_cast<size_t>(cs) * S + 16, a.sum ? a.sum + xo : nullptr,
                         a.out8 ? a.out8 + xo : nullptr);
    ps = cs;
    cs = cs == 1 ? 2 : 1;
  }
}

// ---------------------------------------------------------------- SSE2 kernels
#if defined(KESTREL_STEREO_SSE2)
void accumulate_absdiff_sse2(const uint8_t* left, const uint8_t* rrev, int W, int D, int min_d, bool sub,
                             uint16_t* colsum) {
  const __m128i zero = _mm_setzero_si128();
  for (int x = 0; x < W; ++x) {
    const __m128i l = _mm_set1_epi8(static_cast<char>(left[x]));
    const uint8_t* r = rrev + (W - 1 - x + min_d);
    uint16_t* cs = colsum + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; k += 16) {
      const __m128i rv = _mm_loadu_si128(reinterpret_cast<const __m128i*>(r + k));
      const __m128i ad = _mm_or_si128(_mm_subs_epu8(l, rv), _mm_subs_epu8(rv, l));
      __m128i* p0 = reinterpret_cast<__m128i*>(cs + k);
      __m128i* p1 = reinterpret_cast<__m128i*>(cs + k + 8);
      const __m128i lo = _mm_unpacklo_epi8(ad, zero), hi = _mm_unpackhi_epi8(ad, zero);
      if (sub) {
        _mm_storeu_si128(p0, _mm_sub_epi16(_mm_loadu_si128(p0), lo));
        _mm_storeu_si128(p1, _mm_sub_epi16(_mm_loadu_si128(p1), hi));
      } else {
        _mm_storeu_si128(p0, _mm_add_epi16(_mm_loadu_si128(p0), lo));
        _mm_storeu_si128(p1, _mm_add_epi16(_mm_loadu_si128(p1), hi));
      }
    }
  }
}

void accumulate_sqdiff_sse2(const uint8_t* left, const uint8_t* rrev, int W, int D, int min_d, bool sub,
                            int32_t* colsum) {
  const __m128i zero = _mm_setzero_si128();
  for (int x = 0; x < W; ++x) {
    const __m128i l = _mm_set1_epi8(static_cast<char>(left[x]));
    const uint8_t* r = rrev + (W - 1 - x + min_d);
    int32_t* cs = colsum + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; k += 16) {
      const __m128i rv = _mm_loadu_si128(reinterpret_cast<const __m128i*>(r + k));
      const __m128i ad = _mm_or_si128(_mm_subs_epu8(l, rv), _mm_subs_epu8(rv, l));
      const __m128i lo = _mm_unpacklo_epi8(ad, zero), hi = _mm_unpackhi_epi8(ad, zero);
      const __m128i sq[2] = {_mm_mullo_epi16(lo, lo), _mm_mullo_epi16(hi, hi)};
      for (int h = 0; h < 2; ++h) {
        const __m128i parts[2] = {_mm_unpacklo_epi16(sq[h], zero), _mm_unpackhi_epi16(sq[h], zero)};
        for (int q = 0; q < 2; ++q) {
          __m128i* ptr = reinterpret_cast<__m128i*>(cs + k + h * 8 + q * 4);
          const __m128i v = _mm_loadu_si128(ptr);
          _mm_storeu_si128(ptr, sub ? _mm_sub_epi32(v, parts[q]) : _mm_add_epi32(v, parts[q]));
        }
      }
    }
  }
}

template <typename T, int kLanes, typename Add, typename Sub>
void box_filter_row_sse2(const T* colsum, int W, int D, int r, T* out, Add add, Sub sub) {
  if (W < 2 * r + 1) return;
  for (int k = 0; k < D; k += kLanes) {
    __m128i acc = _mm_setzero_si128();
    for (int i = 0; i <= 2 * r; ++i)
      acc = add(acc, _mm_loadu_si128(reinterpret_cast<const __m128i*>(colsum + static_cast<size_t>(i) * D + k)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + static_cast<size_t>(r) * D + k), acc);
  }
  for (int x = r + 1; x < W - r; ++x) {
    const T* a = colsum + static_cast<size_t>(x + r) * D;
    const T* s = colsum + static_cast<size_t>(x - r - 1) * D;
    const T* prev = out + static_cast<size_t>(x - 1) * D;
    T* cur = out + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; k += kLanes) {
      const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(prev + k));
      const __m128i va = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + k));
      const __m128i vs = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + k));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(cur + k), sub(add(v, va), vs));
    }
  }
}

inline __m128i popcnt8_sse2(__m128i v) {
  const __m128i m1 = _mm_set1_epi8(0x55), m2 = _mm_set1_epi8(0x33), m4 = _mm_set1_epi8(0x0F);
  v = _mm_sub_epi8(v, _mm_and_si128(_mm_srli_epi16(v, 1), m1));
  v = _mm_add_epi8(_mm_and_si128(v, m2), _mm_and_si128(_mm_srli_epi16(v, 2), m2));
  return _mm_and_si128(_mm_add_epi8(v, _mm_srli_epi16(v, 4)), m4);
}

void census_cost_row_sse2(const uint8_t* const lp[4], const uint8_t* const rp[4], int W, int D, int min_d,
                          uint8_t* cost) {
  for (int x = 0; x < W; ++x) {
    const int j0 = W - 1 - x + min_d;
    __m128i l[4];
    for (int p = 0; p < 4; ++p) l[p] = _mm_set1_epi8(static_cast<char>(lp[p][x]));
    uint8_t* c = cost + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; k += 16) {
      __m128i acc = _mm_setzero_si128();
      for (int p = 0; p < 4; ++p) {
        const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rp[p] + j0 + k));
        acc = _mm_add_epi8(acc, popcnt8_sse2(_mm_xor_si128(v, l[p])));
      }
      _mm_storeu_si128(reinterpret_cast<__m128i*>(c + k), acc);
    }
  }
}

void bt_cost_row_sse2(const uint8_t* left, const uint8_t* lmin, const uint8_t* lmax, const uint8_t* rrev,
                      const uint8_t* rmin, const uint8_t* rmax, int W, int D, int min_d, uint8_t* cost) {
  const __m128i cap = _mm_set1_epi8(63);
  for (int x = 0; x < W; ++x) {
    const int j0 = W - 1 - x + min_d;
    const __m128i il = _mm_set1_epi8(static_cast<char>(left[x]));
    const __m128i ilmin = _mm_set1_epi8(static_cast<char>(lmin[x]));
    const __m128i ilmax = _mm_set1_epi8(static_cast<char>(lmax[x]));
    uint8_t* c = cost + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; k += 16) {
      const __m128i ir = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rrev + j0 + k));
      const __m128i irmin = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rmin + j0 + k));
      const __m128i irmax = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rmax + j0 + k));
      const __m128i a = _mm_max_epu8(_mm_subs_epu8(il, irmax), _mm_subs_epu8(irmin, il));
      const __m128i b = _mm_max_epu8(_mm_subs_epu8(ir, ilmax), _mm_subs_epu8(ilmin, ir));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(c + k), _mm_min_epu8(_mm_min_epu8(a, b), cap));
    }
  }
}

inline uint8_t hmin_epu8(__m128i v) {
  v = _mm_min_epu8(v, _mm_srli_si128(v, 8));
  v = _mm_min_epu8(v, _mm_srli_si128(v, 4));
  v = _mm_min_epu8(v, _mm_srli_si128(v, 2));
  v = _mm_min_epu8(v, _mm_srli_si128(v, 1));
  return static_cast<uint8_t>(_mm_cvtsi128_si32(v) & 0xFF);
}

uint8_t sgm_path_step_sse2(const uint8_t* c, const uint8_t* lp, uint8_t min_lp, uint8_t* lr, int D, int P1,
                           int P2, uint16_t* sum, bool init, uint8_t* out8) {
  const __m128i p1 = _mm_set1_epi8(static_cast<char>(P1));
  const __m128i cap = _mm_set1_epi8(static_cast<char>(min_lp + P2));
  const __m128i mlp = _mm_set1_epi8(static_cast<char>(min_lp));
  const __m128i zero = _mm_setzero_si128();
  __m128i vmin = _mm_set1_epi8(static_cast<char>(0xFF));
  for (int k = 0; k < D; k += 16) {
    const __m128i l0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(lp + k));
    const __m128i lm = _mm_loadu_si128(reinterpret_cast<const __m128i*>(lp + k - 1));
    const __m128i lpp = _mm_loadu_si128(reinterpret_cast<const __m128i*>(lp + k + 1));
    __m128i t = _mm_min_epu8(l0, _mm_min_epu8(_mm_adds_epu8(lm, p1), _mm_adds_epu8(lpp, p1)));
    t = _mm_sub_epi8(_mm_min_epu8(t, cap), mlp);
    const __m128i v = _mm_add_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c + k)), t);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(lr + k), v);
    if (out8) _mm_storeu_si128(reinterpret_cast<__m128i*>(out8 + k), v);
    vmin = _mm_min_epu8(vmin, v);
    if (sum) {
      __m128i* s0 = reinterpret_cast<__m128i*>(sum + k);
      __m128i* s1 = reinterpret_cast<__m128i*>(sum + k + 8);
      const __m128i w0 = _mm_unpacklo_epi8(v, zero), w1 = _mm_unpackhi_epi8(v, zero);
      _mm_storeu_si128(s0, init ? w0 : _mm_add_epi16(_mm_loadu_si128(s0), w0));
      _mm_storeu_si128(s1, init ? w1 : _mm_add_epi16(_mm_loadu_si128(s1), w1));
    }
  }
  return hmin_epu8(vmin);
}

inline int16_t hmin_epi16(__m128i v) {
  v = _mm_min_epi16(v, _mm_srli_si128(v, 8));
  v = _mm_min_epi16(v, _mm_srli_si128(v, 4));
  v = _mm_min_epi16(v, _mm_srli_si128(v, 2));
  return static_cast<int16_t>(_mm_cvtsi128_si32(v) & 0xFFFF);
}

// 16-bit selection: signed compares on values biased by 0x8000.
void select_pixel_sse2(const uint16_t* c_in, int x, int kmax, const SelectParams& p, uint16_t* rcost,
                       int16_t* rdisp, float* out, int16_t* best_out) {
  const int D = p.D;
  alignas(16) uint16_t masked[256];
  const uint16_t* c = c_in;
  if (kmax < D - 1) {  // candidates beyond kmax do not exist: cost 0xFFFF never wins
    std::copy(c_in, c_in + kmax + 1, masked);
    std::fill(masked + kmax + 1, masked + D, 0xFFFF);
    c = masked;
  }
  const __m128i bias = _mm_set1_epi16(static_cast<short>(0x8000));
  __m128i vmin = _mm_set1_epi16(0x7FFF);
  for (int k = 0; k < D; k += 8)
    vmin = _mm_min_epi16(vmin, _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c + k)), bias));
  const int16_t best_b = hmin_epi16(vmin);
  const uint16_t best = static_cast<uint16_t>(best_b ^ 0x8000);
  const __m128i vbest = _mm_set1_epi16(best_b);
  int bk = 0;
  for (int k = 0; k < D; k += 8) {
    const __m128i v = _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c + k)), bias);
    const int m = _mm_movemask_epi8(_mm_cmpeq_epi16(v, vbest));
    if (m) {
      bk = k + __builtin_ctz(m) / 2;
      break;
    }
  }
  if (p.lr_check) {
    uint16_t* rc = rcost + (p.W - 1 - x + p.min_d);
    int16_t* rd = rdisp + (p.W - 1 - x + p.min_d);
    const __m128i iota = _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7);
    for (int k = 0; k < D; k += 8) {
      const __m128i v = _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c + k)), bias);
      __m128i* prc = reinterpret_cast<__m128i*>(rc + k);
      __m128i* prd = reinterpret_cast<__m128i*>(rd + k);
      const __m128i r = _mm_xor_si128(_mm_loadu_si128(prc), bias);
      const __m128i m = _mm_cmpgt_epi16(r, v);
      _mm_storeu_si128(prc, _mm_xor_si128(_mm_min_epi16(r, v), bias));
      const __m128i nk = _mm_add_epi16(_mm_set1_epi16(static_cast<short>(p.min_d + k)), iota);
      const __m128i od = _mm_loadu_si128(prd);
      _mm_storeu_si128(prd, _mm_or_si128(_mm_and_si128(m, nk), _mm_andnot_si128(m, od)));
    }
  }
  if (p.uniqueness > 0) {
    const int64_t thr = u16_threshold(best, p.uniqueness);
    const __m128i vthr = _mm_set1_epi16(static_cast<short>(static_cast<uint16_t>(thr) ^ 0x8000));
    for (int k = 0; k < D; k += 8) {
      const __m128i v = _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c + k)), bias);
      int m = 0xFFFF & ~_mm_movemask_epi8(_mm_cmpgt_epi16(v, vthr));  // lanes with c <= thr
      for (int n = bk - 1; n <= bk + 1; ++n)
        if (n >= k && n < k + 8) m &= ~(3 << (2 * (n - k)));
      if (m) return;
    }
  }
  best_out[x] = static_cast<int16_t>(p.min_d + bk);
  out[x] = static_cast<float>(p.min_d + bk) + refine(c, bk, kmax, p.subpixel);
}
#endif  // SSE2

// ---------------------------------------------------------------- AVX2 kernels
#if defined(KESTREL_STEREO_AVX2)
__attribute__((target("avx2"))) inline __m256i popcnt8_avx2(__m256i v) {
  const __m256i lut = _mm256_setr_epi8(0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1,
                                       2, 2, 3, 2, 3, 3, 4);
  const __m256i m4 = _mm256_set1_epi8(0x0F);
  const __m256i lo = _mm256_shuffle_epi8(lut, _mm256_and_si256(v, m4));
  const __m256i hi = _mm256_shuffle_epi8(lut, _mm256_and_si256(_mm256_srli_epi16(v, 4), m4));
  return _mm256_add_epi8(lo, hi);
}

__attribute__((target("avx2"))) void census_cost_row_avx2(const uint8_t* const lp[4], const uint8_t* const rp[4],
                                                          int W, int D, int min_d, uint8_t* cost) {
  for (int x = 0; x < W; ++x) {
    const int j0 = W - 1 - x + min_d;
    __m256i l[4];
    for (int p = 0; p < 4; ++p) l[p] = _mm256_set1_epi8(static_cast<char>(lp[p][x]));
    uint8_t* c = cost + static_cast<size_t>(x) * D;
    int k = 0;
    for (; k + 32 <= D; k += 32) {
      __m256i acc = _mm256_setzero_si256();
      for (int p = 0; p < 4; ++p) {
        const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rp[p] + j0 + k));
        acc = _mm256_add_epi8(acc, popcnt8_avx2(_mm256_xor_si256(v, l[p])));
      }
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(c + k), acc);
    }
    for (; k < D; k += 16) {
      __m128i acc = _mm_setzero_si128();
      for (int p = 0; p < 4; ++p) {
        const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rp[p] + j0 + k));
        acc = _mm_add_epi8(acc, popcnt8_sse2(_mm_xor_si128(v, _mm256_castsi256_si128(l[p]))));
      }
      _mm_storeu_si128(reinterpret_cast<__m128i*>(c + k), acc);
    }
  }
}

__attribute__((target("avx2"))) inline uint8_t sgm_path_step_avx2(const uint8_t* c, const uint8_t* lp, uint8_t min_lp,
                                                           uint8_t* lr, int D, int P1, int P2, uint16_t* sum, bool init, uint8_t* out8) {
  if (D % 32 != 0) return sgm_path_step_sse2(c, lp, min_lp, lr, D, P1, P2, sum, init, out8);
  const __m256i p1 = _mm256_set1_epi8(static_cast<char>(P1));
  const __m256i cap = _mm256_set1_epi8(static_cast<char>(min_lp + P2));
  const __m256i mlp = _mm256_set1_epi8(static_cast<char>(min_lp));
  __m256i vmin = _mm256_set1_epi8(static_cast<char>(0xFF));
  for (int k = 0; k < D; k += 32) {
    const __m256i l0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp + k));
    const __m256i lm = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp + k - 1));
    const __m256i lpp = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp + k + 1));
    __m256i t = _mm256_min_epu8(l0, _mm256_min_epu8(_mm256_adds_epu8(lm, p1), _mm256_adds_epu8(lpp, p1)));
    t = _mm256_sub_epi8(_mm256_min_epu8(t, cap), mlp);
    const __m256i v = _mm256_add_epi8(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(c + k)), t);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(lr + k), v);
    if (out8) _mm256_storeu_si256(reinterpret_cast<__m256i*>(out8 + k), v);
    vmin = _mm256_min_epu8(vmin, v);
    if (sum) {
      __m256i* s0 = reinterpret_cast<__m256i*>(sum + k);
      __m256i* s1 = reinterpret_cast<__m256i*>(sum + k + 16);
      const __m256i w0 = _mm256_cvtepu8_epi16(_mm256_castsi256_si128(v));
      const __m256i w1 = _mm256_cvtepu8_epi16(_mm256_extracti128_si256(v, 1));
      _mm256_storeu_si256(s0, init ? w0 : _mm256_add_epi16(_mm256_loadu_si256(s0), w0));
      _mm256_storeu_si256(s1, init ? w1 : _mm256_add_epi16(_mm256_loadu_si256(s1), w1));
    }
  }
  const __m128i m = _mm_min_epu8(_mm256_castsi256_si128(vmin), _mm256_extracti128_si256(vmin, 1));
  return hmin_epu8(m);
}

__attribute__((target("avx2"))) void select_pixel_avx2(const uint16_t* c_in, int x, int kmax, const SelectParams& p,
                                                       uint16_t* rcost, int16_t* rdisp, float* out,
                                                       int16_t* best_out) {
  const int D = p.D;
  if (D % 16 != 0) return select_pixel_sse2(c_in, x, kmax, p, rcost, rdisp, out, best_out);
  alignas(32) uint16_t masked[256];
  const uint16_t* c = c_in;
  if (kmax < D - 1) {
    std::copy(c_in, c_in + kmax + 1, masked);
    std::fill(masked + kmax + 1, masked + D, 0xFFFF);
    c = masked;
  }
  const __m256i bias = _mm256_set1_epi16(static_cast<short>(0x8000));
#define ld(q) _mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(q)), bias)
  // Pass 1: minimum and (independent of it) the right-image candidates.
  __m256i vmin = _mm256_set1_epi16(0x7FFF);
  uint16_t* rc = rcost + (p.W - 1 - x + p.min_d);
  int16_t* rd = rdisp + (p.W - 1 - x + p.min_d);
  const __m256i iota = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  for (int k = 0; k < D; k += 16) {
    const __m256i v = ld(c + k);
    vmin = _mm256_min_epi16(vmin, v);
    if (p.lr_check) {
      __m256i* prc = reinterpret_cast<__m256i*>(rc + k);
      __m256i* prd = reinterpret_cast<__m256i*>(rd + k);
      const __m256i r = _mm256_xor_si256(_mm256_loadu_si256(prc), bias);
      const __m256i gt = _mm256_cmpgt_epi16(r, v);
      _mm256_storeu_si256(prc, _mm256_xor_si256(_mm256_min_epi16(r, v), bias));
      const __m256i nk = _mm256_add_epi16(_mm256_set1_epi16(static_cast<short>(p.min_d + k)), iota);
      _mm256_storeu_si256(prd, _mm256_blendv_epi8(_mm256_loadu_si256(prd), nk, gt));
    }
  }
  const int16_t best_b =
      hmin_epi16(_mm_min_epi16(_mm256_castsi256_si128(vmin), _mm256_extracti128_si256(vmin, 1)));
  const uint16_t best = static_cast<uint16_t>(best_b ^ 0x8000);
  const __m256i vbest = _mm256_set1_epi16(best_b);
  // Pass 2: first index of the minimum and the candidates within the uniqueness margin.
  const bool uniq = p.uniqueness > 0;
  const __m256i vthr = _mm256_set1_epi16(
      static_cast<short>(static_cast<uint16_t>(uniq ? u16_threshold(best, p.uniqueness) : 0) ^ 0x8000));
  unsigned le[16];
  int bk = -1, n_le = 0;
  for (int k = 0, chunk = 0; k < D; k += 16, ++chunk) {
    const __m256i v = ld(c + k);
    if (bk < 0) {
      const unsigned mm = static_cast<unsigned>(_mm256_movemask_epi8(_mm256_cmpeq_epi16(v, vbest)));
      if (mm) bk = k + __builtin_ctz(mm) / 2;
    }
    if (uniq) {
      le[chunk] = ~static_cast<unsigned>(_mm256_movemask_epi8(_mm256_cmpgt_epi16(v, vthr)));
      n_le += __builtin_popcount(le[chunk]) / 2;
    }
  }
  if (uniq) {
    for (int n = std::max(0, bk - 1); n <= std::min(D - 1, bk + 1); ++n)
      n_le -= (le[n / 16] >> (2 * (n % 16))) & 1u;
    if (n_le > 0) return;
  }
#undef ld
  best_out[x] = static_cast<int16_t>(p.min_d + bk);
  out[x] = static_cast<float>(p.min_d + bk) + refine(c, bk, kmax, p.subpixel);
}
#endif  // AVX2

#if defined(KESTREL_STEREO_AVX2)
__attribute__((target("avx2"))) void sgm_path_row_avx2(const PathRowArgs& a) {
  const int D = a.D, P1 = a.P1, P2 = a.P2;
  const bool init = a.sum_init;
  path_row_generic(a, [&](const uint8_t* c, const uint8_t* lp, uint8_t mlp, uint8_t* lr, uint16_t* sum,
                          uint8_t* out8) __attribute__((target("avx2"))) {
    return sgm_path_step_avx2(c, lp, mlp, lr, D, P1, P2, sum, init, out8);
  });
}
#endif  // AVX2 row

// ---------------------------------------------------------------- fused AVX2 SGM
#if defined(KESTREL_STEREO_AVX2)
#define KESTREL_AVX2 __attribute__((target("avx2")))

// Path costs of one pixel padded to NV * 32 disparity lanes. Lanes >= D are forced to 255,
// which is exactly the scalar kernel's pad byte after the last disparity, so the k + 1
// neighbour of the last real disparity and the path minimum come out identical.
template <int NV>
struct FusedCtx {
  int W = 0, D = 0, min_d = 0;
  __m256i p1, p2, tail;  // tail: 255 in lanes >= D of the last vector, else 0
  __m256i ones255;
};

KESTREL_AVX2 inline uint8_t hmin32_epu8(__m256i v) {
  __m128i m = _mm_min_epu8(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  m = _mm_min_epu8(m, _mm_srli_epi16(m, 8));  // high bytes become 0 -> u16 lanes hold the pair minimum
  return static_cast<uint8_t>(_mm_cvtsi128_si32(_mm_minpos_epu16(m)));
}

// One path step: lr = c + min(lp, lp[k-1] + P1, lp[k+1] + P1, min_lp + P2) - min_lp, with the
// neighbours already shifted into lm / lq. Returns the new minimum.
template <int NV>
KESTREL_AVX2 inline uint8_t fused_step(const FusedCtx<NV>& f, const __m256i* c, const __m256i* l0, const __m256i* lm,
                                       const __m256i* lq, uint8_t min_lp, __m256i* out) {
  const __m256i mlp = _mm256_set1_epi8(static_cast<char>(min_lp));
  const __m256i cap = _mm256_adds_epu8(mlp, f.p2);
  __m256i vmin = f.ones255;
  for (int j = 0; j < NV; ++j) {
    // min(lm + P1, lq + P1) == min(lm, lq) + P1 for saturating adds: one add instead of two.
    __m256i t = _mm256_min_epu8(l0[j], _mm256_adds_epu8(_mm256_min_epu8(lm[j], lq[j]), f.p1));
    t = _mm256_sub_epi8(_mm256_min_epu8(t, cap), mlp);
    __m256i v = _mm256_add_epi8(c[j], t);
    if (j == NV - 1) v = _mm256_or_si256(v, f.tail);
    out[j] = v;
    vmin = _mm256_min_epu8(vmin, v);
  }
  return hmin32_epu8(vmin);
}

// Step from a stored predecessor (vertical/diagonal paths): pads at p[-1] and p[NV*32] are 255.
template <int NV>
KESTREL_AVX2 inline uint8_t fused_step_mem(const FusedCtx<NV>& f, const __m256i* c, const uint8_t* p, uint8_t min_lp,
                                           __m256i* out) {
  __m256i l0[NV], lm[NV], lq[NV];
  for (int j = 0; j < NV; ++j) {
    l0[j] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 32 * j));
    lm[j] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 32 * j - 1));
    lq[j] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 32 * j + 1));
  }
  return fused_step(f, c, l0, lm, lq, min_lp, out);
}

// Step from the predecessor held in registers (horizontal paths): shifting by one lane in
// registers avoids reloading a just-stored row at a one-byte offset (store-forwarding stall).
template <int NV>
KESTREL_AVX2 inline uint8_t fused_step_reg(const FusedCtx<NV>& f, const __m256i* c, __m256i* state, uint8_t min_lp) {
  __m256i lm[NV], lq[NV];
  for (int j = 0; j < NV; ++j) {
    const __m256i before = j == 0 ? f.ones255 : state[j - 1];
    const __m256i after = j == NV - 1 ? f.ones255 : state[j + 1];
    lm[j] = _mm256_alignr_epi8(state[j], _mm256_permute2x128_si256(before, state[j], 0x21), 15);
    lq[j] = _mm256_alignr_epi8(_mm256_permute2x128_si256(state[j], after, 0x21), state[j], 1);
  }
  __m256i out[NV];
  const uint8_t m = fused_step(f, c, state, lm, lq, min_lp, out);
  for (int j = 0; j < NV; ++j) state[j] = out[j];
  return m;
}

KESTREL_AVX2 inline __m256i popcnt8_avx2_lut(__m256i v, __m256i lut, __m256i m4) {
  return _mm256_add_epi8(_mm256_shuffle_epi8(lut, _mm256_and_si256(v, m4)),
                         _mm256_shuffle_epi8(lut, _mm256_and_si256(_mm256_srli_epi16(v, 4), m4)));
}

// Cost vectors of one pixel, computed from census planes (or loaded from a BT cost row).
template <int NV>
struct FusedCostRow {
  bool census = true;
  const uint8_t* l[4] = {};
  const uint8_t* r[4] = {};
  const uint8_t* row = nullptr;  // BT: W x D
  int invalid = 31;

  KESTREL_AVX2 void at(const FusedCtx<NV>& f, int x, __m256i* c) const {
    if (!census) {
      for (int j = 0; j < NV; ++j)
        c[j] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(row + static_cast<size_t>(x) * f.D + 32 * j));
      return;
    }
    const __m256i lut = _mm256_setr_epi8(0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1,
                                         2, 2, 3, 2, 3, 3, 4);
    const __m256i m4 = _mm256_set1_epi8(0x0F);
    const int j0 = f.W - 1 - x + f.min_d;
    __m256i lv[4];
    for (int p = 0; p < 4; ++p) lv[p] = _mm256_set1_epi8(static_cast<char>(l[p][x]));
    for (int j = 0; j < NV; ++j) {
      __m256i acc = _mm256_setzero_si256();
      for (int p = 0; p < 4; ++p) {
        const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(r[p] + j0 + 32 * j));
        acc = _mm256_add_epi8(acc, popcnt8_avx2_lut(_mm256_xor_si256(v, lv[p]), lut, m4));
      }
      c[j] = acc;
    }
    // Candidates whose right pixel lies left of the image cost the maximum (as census_cost_fixup).
    const int kmax = x - f.min_d;
    if (kmax < f.D - 1) {
      const __m256i iota = _mm256_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19,
                                            20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31);
      const __m256i inv = _mm256_set1_epi8(static_cast<char>(invalid));
      for (int j = 0; j < NV; ++j) {
        const int thr = std::clamp(kmax - 32 * j, -1, 31);
        const __m256i bad = _mm256_cmpgt_epi8(iota, _mm256_set1_epi8(static_cast<char>(thr)));
        c[j] = _mm256_blendv_epi8(c[j], inv, bad);
      }
    }
  }
};

// 16-bit sums of a pixel live in registers (acc[2j], acc[2j+1] = disparities 32j..32j+31) so
// each path adds without a load/store round trip.
KESTREL_AVX2 inline void widen_acc(const __m256i v, __m256i* acc) {
  acc[0] = _mm256_add_epi16(acc[0], _mm256_cvtepu8_epi16(_mm256_castsi256_si128(v)));
  acc[1] = _mm256_add_epi16(acc[1], _mm256_cvtepu8_epi16(_mm256_extracti128_si256(v, 1)));
}
KESTREL_AVX2 inline void load_acc(const uint16_t* p, int n, __m256i* acc) {
  for (int w = 0; w < n; ++w) acc[w] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 16 * w));
}
KESTREL_AVX2 inline void store_acc(const __m256i* acc, int n, uint16_t* p) {
  for (int w = 0; w < n; ++w) _mm256_storeu_si256(reinterpret_cast<__m256i*>(p + 16 * w), acc[w]);
}

// Winner-take-all of one pixel on NW x 16 costs that stay below 0x8000 (so signed 16-bit
// compares are exact and 0x7FFF marks excluded candidates): same decisions as
// select_pixel_scalar. `rcost` starts at 0x7FFF. Needs best * (100 + uniqueness) / 100 < 0x7FFF.
template <int NW>
KESTREL_AVX2 inline void select_pixel_small(const uint16_t* s, int x, int kmax, const SelectParams& p,
                                            int16_t* rcost, int16_t* rdisp, float* out, int16_t* best_out) {
  const __m256i iota = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m256i excluded = _mm256_set1_epi16(0x7FFF);
  __m256i v[NW];
  for (int w = 0; w < NW; ++w) v[w] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 16 * w));
  if (kmax < 16 * NW - 1) {  // candidates beyond kmax (left of the image, or padding lanes) never win
    for (int w = 0; w < NW; ++w) {
      const __m256i bad =
          _mm256_cmpgt_epi16(iota, _mm256_set1_epi16(static_cast<short>(std::clamp(kmax - 16 * w, -1, 15))));
      v[w] = _mm256_blendv_epi8(v[w], excluded, bad);
    }
  }
  __m256i vmin = v[0];
  for (int w = 1; w < NW; ++w) vmin = _mm256_min_epi16(vmin, v[w]);
  const __m128i m128 = _mm_min_epu16(_mm256_castsi256_si128(vmin), _mm256_extracti128_si256(vmin, 1));
  const int best = _mm_cvtsi128_si32(_mm_minpos_epu16(m128)) & 0xFFFF;
  const __m256i vbest = _mm256_set1_epi16(static_cast<short>(best));
  int bk = 0;
  for (int w = 0; w < NW; ++w) {
    const unsigned mm = static_cast<unsigned>(_mm256_movemask_epi8(_mm256_cmpeq_epi16(v[w], vbest)));
    if (mm) {
      bk = 16 * w + __builtin_ctz(mm) / 2;
      break;
    }
  }
  if (p.lr_check) {
    int16_t* rc = rcost + (p.W - 1 - x + p.min_d);
    int16_t* rd = rdisp + (p.W - 1 - x + p.min_d);
    for (int w = 0; w < NW; ++w) {
      __m256i* prc = reinterpret_cast<__m256i*>(rc + 16 * w);
      __m256i* prd = reinterpret_cast<__m256i*>(rd + 16 * w);
      const __m256i r = _mm256_loadu_si256(prc);
      const __m256i gt = _mm256_cmpgt_epi16(r, v[w]);
      _mm256_storeu_si256(prc, _mm256_min_epi16(r, v[w]));
      const __m256i nk = _mm256_add_epi16(_mm256_set1_epi16(static_cast<short>(p.min_d + 16 * w)), iota);
      _mm256_storeu_si256(prd, _mm256_blendv_epi8(_mm256_loadu_si256(prd), nk, gt));
    }
  }
  if (p.uniqueness > 0) {
    const __m256i vthr = _mm256_set1_epi16(static_cast<short>(u16_threshold(best, p.uniqueness)));
    const __m256i lo = _mm256_set1_epi16(static_cast<short>(bk - 1)), hi = _mm256_set1_epi16(static_cast<short>(bk + 1));
    __m256i any = _mm256_setzero_si256();
    for (int w = 0; w < NW; ++w) {
      const __m256i k = _mm256_add_epi16(iota, _mm256_set1_epi16(static_cast<short>(16 * w)));
      const __m256i near = _mm256_andnot_si256(_mm256_cmpgt_epi16(lo, k), _mm256_andnot_si256(_mm256_cmpgt_epi16(k, hi), _mm256_set1_epi16(-1)));
      any = _mm256_or_si256(any, _mm256_andnot_si256(_mm256_or_si256(near, _mm256_cmpgt_epi16(v[w], vthr)), _mm256_set1_epi16(-1)));
    }
    if (!_mm256_testz_si256(any, any)) return;
  }
  best_out[x] = static_cast<int16_t>(p.min_d + bk);
  out[x] = static_cast<float>(p.min_d + bk) + refine(s, bk, kmax, p.subpixel);
}

// Row-local rows of one vertical/diagonal path: slot s (0..W+1) holds column s-1, slots 0 and
// W+1 are the outside predecessors (zero costs, minimum 0).
struct FusedSlots {
  uint8_t* base = nullptr;
  uint8_t* mins = nullptr;
  int stride = 0;
  uint8_t* slot(int s) const { return base + static_cast<size_t>(s) * stride + 32; }
};

template <int NV>
void init_slots(const FusedSlots& s, int W, int D) {
  for (int i = 0; i < W + 2; ++i) {
    uint8_t* p = s.slot(i);
    std::memset(p - 32, 255, static_cast<size_t>(s.stride));
    std::memset(p, 0, static_cast<size_t>(D));
  }
  std::memset(s.mins, 0, static_cast<size_t>(W + 2));
}

template <int NV>
KESTREL_AVX2 void sgm_fused_band(const SgmFusedCost& cost_src, int W, int D, int min_d, int P1, int P2, bool eight,
                                 int y_begin, int y_end, int out_begin, int out_end, const SelectParams& sp,
                                 float* disp, size_t disp_step, SgmFusedWorkspace* ws, SelectScratch* scratch) {
  constexpr int Dp = NV * 32;
  FusedCtx<NV> f;
  f.W = W;
  f.D = D;
  f.min_d = min_d;
  f.p1 = _mm256_set1_epi8(static_cast<char>(P1));
  f.p2 = _mm256_set1_epi8(static_cast<char>(P2));
  f.ones255 = _mm256_set1_epi8(static_cast<char>(0xFF));
  alignas(32) uint8_t tail[32];
  for (int i = 0; i < 32; ++i) tail[i] = (Dp - 32 + i) >= D ? 255 : 0;
  f.tail = _mm256_load_si256(reinterpret_cast<const __m256i*>(tail));

  const int rows = y_end - y_begin;
  const size_t px = static_cast<size_t>(W) * Dp;
  const int ndir = eight ? 3 : 1;
  const int dir_dx[3] = {0, 1, -1};
  if (eight) {
    if (ws->down16.size() < px * rows) ws->down16.resize(px * rows);
  } else if (ws->down8.size() < px * rows) {
    ws->down8.resize(px * rows);
  }
  const int stride = Dp + 64;
  const size_t slots_bytes = static_cast<size_t>(W + 2) * stride;
  if (ws->slots.size() < slots_bytes * 2 * ndir) ws->slots.resize(slots_bytes * 2 * ndir);
  if (ws->mins.size() < static_cast<size_t>(W + 2) * 2 * ndir) ws->mins.resize(static_cast<size_t>(W + 2) * 2 * ndir);
  if (ws->row_cost.size() < px + 64) ws->row_cost.resize(px + 64);
  if (ws->sum.size() < px) ws->sum.resize(px);
  if (!cost_src.census && ws->bt_cost.size() < static_cast<size_t>(W) * D + 64)
    ws->bt_cost.resize(static_cast<size_t>(W) * D + 64);
  FusedSlots prev[3], cur[3];
  for (int i = 0; i < ndir; ++i) {
    prev[i] = {ws->slots.data() + slots_bytes * (2 * i), ws->mins.data() + (W + 2) * (2 * i), stride};
    cur[i] = {ws->slots.data() + slots_bytes * (2 * i + 1), ws->mins.data() + (W + 2) * (2 * i + 1), stride};
  }
  FusedCostRow<NV> cr;
  cr.census = cost_src.census;
  cr.invalid = cost_src.census_invalid;
  // Steps every vertical/diagonal path at column x from the previous row; sink(path, vector, L).
  auto vertical_steps = [&](int x, const __m256i* c, auto sink) KESTREL_AVX2 {
    __m256i v[NV];
    for (int i = 0; i < ndir; ++i) {
      const int ps = x - dir_dx[i] + 1;
      cur[i].mins[x + 1] = fused_step_mem<NV>(f, c, prev[i].slot(ps), prev[i].mins[ps], v);
      uint8_t* o = cur[i].slot(x + 1);
      for (int j = 0; j < NV; ++j) {
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(o + 32 * j), v[j]);
        sink(i, j, v[j]);
      }
    }
  };
  auto load_row = [&](int y) {
    if (cr.census) {
      cost_src.planes(y, cr.l, cr.r);
    } else {
      cost_src.row(y, ws->bt_cost.data());
      cr.row = ws->bt_cost.data();
    }
  };

  // Pass 1, top to bottom: downward paths, stored for pass 2.
  for (int i = 0; i < ndir; ++i) {
    init_slots<NV>(prev[i], W, D);
    init_slots<NV>(cur[i], W, D);
  }
  for (int y = y_begin; y < y_end; ++y) {
    load_row(y);
    uint8_t* d8 = eight ? nullptr : ws->down8.data() + px * (y - y_begin);
    uint16_t* d16 = eight ? ws->down16.data() + px * (y - y_begin) : nullptr;
    for (int x = 0; x < W; ++x) {
      __m256i c[NV], acc[2 * NV];
      cr.at(f, x, c);
      for (int w = 0; w < 2 * NV; ++w) acc[w] = _mm256_setzero_si256();
      vertical_steps(x, c, [&](int, int j, __m256i v) KESTREL_AVX2 {
        if (d8) {
          _mm256_storeu_si256(reinterpret_cast<__m256i*>(d8 + static_cast<size_t>(x) * Dp + 32 * j), v);
        } else {
          widen_acc(v, acc + 2 * j);
        }
      });
      if (d16) store_acc(acc, 2 * NV, d16 + static_cast<size_t>(x) * Dp);
    }
    for (int i = 0; i < ndir; ++i) std::swap(prev[i], cur[i]);
  }

  // Pass 2, bottom to top: upward paths and right-to-left in one sweep, then left-to-right
  // fused with the selection of each pixel.
  for (int i = 0; i < ndir; ++i) {
    init_slots<NV>(prev[i], W, D);
    init_slots<NV>(cur[i], W, D);
  }
  uint16_t* sum = ws->sum.data();
  uint8_t* rc = ws->row_cost.data();
  for (int y = y_end - 1; y >= y_begin; --y) {
    load_row(y);
    const uint8_t* d8 = eight ? nullptr : ws->down8.data() + px * (y - y_begin);
    const uint16_t* d16 = eight ? ws->down16.data() + px * (y - y_begin) : nullptr;
    __m256i h[NV];
    for (int j = 0; j < NV; ++j) h[j] = _mm256_setzero_si256();
    h[NV - 1] = _mm256_or_si256(h[NV - 1], f.tail);
    uint8_t hmin = 0;
    for (int x = W - 1; x >= 0; --x) {
      __m256i c[NV];
      cr.at(f, x, c);
      __m256i acc[2 * NV];
      if (d16) {
        load_acc(d16 + static_cast<size_t>(x) * Dp, 2 * NV, acc);
      } else {
        for (int w = 0; w < 2 * NV; ++w) acc[w] = _mm256_setzero_si256();
      }
      for (int j = 0; j < NV; ++j) {
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(rc + static_cast<size_t>(x) * Dp + 32 * j), c[j]);
        if (d8)
          widen_acc(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(d8 + static_cast<size_t>(x) * Dp + 32 * j)),
                    acc + 2 * j);
      }
      vertical_steps(x, c, [&](int, int j, __m256i v) KESTREL_AVX2 { widen_acc(v, acc + 2 * j); });
      hmin = fused_step_reg<NV>(f, c, h, hmin);
      for (int j = 0; j < NV; ++j) widen_acc(h[j], acc + 2 * j);
      store_acc(acc, 2 * NV, sum + static_cast<size_t>(x) * Dp);
    }
    for (int i = 0; i < ndir; ++i) std::swap(prev[i], cur[i]);

    const bool emit = y >= out_begin && y < out_end;
    float* out = disp + disp_step * static_cast<size_t>(y);
    if (emit) {
      prepare_select(sp, &scratch->rcost16, scratch, out);
      std::fill(scratch->rcost16.begin(), scratch->rcost16.end(), 0x7FFF);
    }
    int16_t* rcost = reinterpret_cast<int16_t*>(scratch->rcost16.data());
    for (int j = 0; j < NV; ++j) h[j] = _mm256_setzero_si256();
    h[NV - 1] = _mm256_or_si256(h[NV - 1], f.tail);
    hmin = 0;
    for (int x = 0; x < W; ++x) {
      __m256i c[NV];
      for (int j = 0; j < NV; ++j)
        c[j] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rc + static_cast<size_t>(x) * Dp + 32 * j));
      hmin = fused_step_reg<NV>(f, c, h, hmin);
      uint16_t* s = sum + static_cast<size_t>(x) * Dp;
      __m256i acc[2 * NV];
      load_acc(s, 2 * NV, acc);
      for (int j = 0; j < NV; ++j) widen_acc(h[j], acc + 2 * j);
      store_acc(acc, 2 * NV, s);
      if (!emit || x < sp.x_begin || x >= sp.x_end) continue;
      const int kmax = std::min(sp.D - 1, x - sp.margin - sp.min_d);
      if (kmax < 0) continue;
      select_pixel_small<2 * NV>(s, x, kmax, sp, rcost, scratch->rdisp.data(), out, scratch->best.data());
    }
    if (emit) finish_lr<uint16_t>(sp, scratch->rdisp.data(), scratch->best.data(), out);
  }
}
#undef KESTREL_AVX2
#endif  // fused AVX2 SGM

}  // namespace

bool sgm_band_fused_avx2(const SgmFusedCost& cost, int W, int D, int min_d, int P1, int P2, bool eight_paths,
                         int work_begin, int work_end, int out_begin, int out_end, const SelectParams& sp,
                         float* disp, size_t disp_step_floats, SgmFusedWorkspace* ws, SelectScratch* scratch) {
#if defined(KESTREL_STEREO_AVX2)
  if (!__builtin_cpu_supports("avx2") || W < 1 || work_end <= work_begin) return false;
  auto run = [&](auto nv) {
    sgm_fused_band<decltype(nv)::value>(cost, W, D, min_d, P1, P2, eight_paths, work_begin, work_end, out_begin,
                                        out_end, sp, disp, disp_step_floats, ws, scratch);
    return true;
  };
  switch ((D + 31) / 32) {
    case 1: return run(std::integral_constant<int, 1>{});
    case 2: return run(std::integral_constant<int, 2>{});
    case 3: return run(std::integral_constant<int, 3>{});
    case 4: return run(std::integral_constant<int, 4>{});
    case 5: return run(std::integral_constant<int, 5>{});
    case 6: return run(std::integral_constant<int, 6>{});
    case 7: return run(std::integral_constant<int, 7>{});
    case 8: return run(std::integral_constant<int, 8>{});
    default: return false;
  }
#else
  (void)cost, (void)W, (void)D, (void)min_d, (void)P1, (void)P2, (void)eight_paths, (void)work_begin,
      (void)work_end, (void)out_begin, (void)out_end, (void)sp, (void)disp, (void)disp_step_floats, (void)ws,
      (void)scratch;
  return false;
#endif
}


namespace {
#if defined(KESTREL_STEREO_AVX2)
__attribute__((target("avx2"))) void update_absdiff_avx2(const uint8_t* la, const uint8_t* ra, const uint8_t* ls,
                                                         const uint8_t* rs, int W, int D, int min_d,
                                                         uint16_t* colsum) {
  for (int x = 0; x < W; ++x) {
    const __m256i va = _mm256_set1_epi8(static_cast<char>(la[x])), vs = _mm256_set1_epi8(static_cast<char>(ls[x]));
    const uint8_t* pa = ra + (W - 1 - x + min_d);
    const uint8_t* ps = rs + (W - 1 - x + min_d);
    uint16_t* cs = colsum + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; k += 16) {
      // 16 disparities per step keeps every D that is a multiple of 16 on this path.
      const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(pa + k));
      const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(ps + k));
      const __m128i la128 = _mm256_castsi256_si128(va), ls128 = _mm256_castsi256_si128(vs);
      const __m128i da = _mm_or_si128(_mm_subs_epu8(la128, a), _mm_subs_epu8(a, la128));
      const __m128i db = _mm_or_si128(_mm_subs_epu8(ls128, b), _mm_subs_epu8(b, ls128));
      __m256i* p = reinterpret_cast<__m256i*>(cs + k);
      const __m256i delta = _mm256_sub_epi16(_mm256_cvtepu8_epi16(da), _mm256_cvtepu8_epi16(db));
      _mm256_storeu_si256(p, _mm256_add_epi16(_mm256_loadu_si256(p), delta));
    }
  }
}

__attribute__((target("avx2"))) void box_filter_row_avx2(const uint16_t* colsum, int W, int D, int r,
                                                         uint16_t* out) {
  if (W < 2 * r + 1) return;
  for (int k = 0; k < D; k += 16) {
    __m256i acc = _mm256_setzero_si256();
    for (int i = 0; i <= 2 * r; ++i)
      acc = _mm256_add_epi16(
          acc, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(colsum + static_cast<size_t>(i) * D + k)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + static_cast<size_t>(r) * D + k), acc);
  }
  for (int x = r + 1; x < W - r; ++x) {
    const uint16_t* a = colsum + static_cast<size_t>(x + r) * D;
    const uint16_t* s = colsum + static_cast<size_t>(x - r - 1) * D;
    const uint16_t* prev = out + static_cast<size_t>(x - 1) * D;
    uint16_t* cur = out + static_cast<size_t>(x) * D;
    for (int k = 0; k < D; k += 16) {
      const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(prev + k));
      const __m256i va = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + k));
      const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + k));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(cur + k), _mm256_sub_epi16(_mm256_add_epi16(v, va), vs));
    }
  }
}
#endif
}  // namespace

// ---------------------------------------------------------------- dispatch
void accumulate_absdiff(const uint8_t* left, const uint8_t* rrev, int W, int D, int min_d, bool subtract,
                        uint16_t* colsum, Isa isa) {
#if defined(KESTREL_STEREO_SSE2)
  if (isa != Isa::kScalar) return accumulate_absdiff_sse2(left, rrev, W, D, min_d, subtract, colsum);
#endif
  accumulate_absdiff_scalar(left, rrev, W, D, min_d, subtract, colsum);
}

void update_absdiff(const uint8_t* l_add, const uint8_t* rrev_add, const uint8_t* l_sub, const uint8_t* rrev_sub, int W,
                    int D, int min_d, uint16_t* colsum, Isa isa) {
#if defined(KESTREL_STEREO_AVX2)
  if (isa == Isa::kAvx2) return update_absdiff_avx2(l_add, rrev_add, l_sub, rrev_sub, W, D, min_d, colsum);
#endif
  accumulate_absdiff(l_add, rrev_add, W, D, min_d, false, colsum, isa);
  accumulate_absdiff(l_sub, rrev_sub, W, D, min_d, true, colsum, isa);
}

void accumulate_sqdiff(const uint8_t* left, const uint8_t* rrev, int W, int D, int min_d, bool subtract,
                       int32_t* colsum, Isa isa) {
#if defined(KESTREL_STEREO_SSE2)
  if (isa != Isa::kScalar) return accumulate_sqdiff_sse2(left, rrev, W, D, min_d, subtract, colsum);
#endif
  accumulate_sqdiff_scalar(left, rrev, W, D, min_d, subtract, colsum);
}

void box_filter_row(const uint16_t* colsum, int W, int D, int r, uint16_t* out, Isa isa) {
#if defined(KESTREL_STEREO_AVX2)
  if (isa == Isa::kAvx2) return box_filter_row_avx2(colsum, W, D, r, out);
#endif
#if defined(KESTREL_STEREO_SSE2)
  if (isa != Isa::kScalar)
    return box_filter_row_sse2<uint16_t, 8>(
        colsum, W, D, r, out, [](__m128i a, __m128i b) { return _mm_add_epi16(a, b); },
        [](__m128i a, __m128i b) { return _mm_sub_epi16(a, b); });
#endif
  box_filter_row_scalar(colsum, W, D, r, out);
}

void box_filter_row(const int32_t* colsum, int W, int D, int r, int32_t* out, Isa isa) {
#if defined(KESTREL_STEREO_SSE2)
  if (isa != Isa::kScalar)
    return box_filter_row_sse2<int32_t, 4>(
        colsum, W, D, r, out, [](__m128i a, __m128i b) { return _mm_add_epi32(a, b); },
        [](__m128i a, __m128i b) { return _mm_sub_epi32(a, b); });
#endif
  box_filter_row_scalar(colsum, W, D, r, out);
}

void select_row(const uint16_t* cost, const SelectParams& p, float* out, SelectScratch* s, Isa isa) {
#if defined(KESTREL_STEREO_SSE2)
  if (isa != Isa::kScalar) {
    prepare_select(p, &s->rcost16, s, out);
#if defined(KESTREL_STEREO_AVX2)
    // Costs (and the uniqueness threshold) below 0x7FFF: signed-lane selection, 16 x 16 lanes at most.
    const int nw = p.D / 16;
    const bool small = isa == Isa::kAvx2 && nw <= 16 &&
                       static_cast<int64_t>(p.max_cost) * (100 + p.uniqueness) / 100 < 0x7FFF;
    int16_t* rcost_small = reinterpret_cast<int16_t*>(s->rcost16.data());
    if (small) std::fill(s->rcost16.begin(), s->rcost16.end(), 0x7FFF);
    auto select_small = [&](const uint16_t* c, int x, int kmax, int16_t* rc) {
      switch (nw) {
#define KESTREL_SELECT_CASE(n) \
  case n: return select_pixel_small<n>(c, x, kmax, p, rc, s->rdisp.data(), out, s->best.data());
        KESTREL_SELECT_CASE(1) KESTREL_SELECT_CASE(2) KESTREL_SELECT_CASE(3) KESTREL_SELECT_CASE(4)
        KESTREL_SELECT_CASE(5) KESTREL_SELECT_CASE(6) KESTREL_SELECT_CASE(7) KESTREL_SELECT_CASE(8)
        KESTREL_SELECT_CASE(9) KESTREL_SELECT_CASE(10) KESTREL_SELECT_CASE(11) KESTREL_SELECT_CASE(12)
        KESTREL_SELECT_CASE(13) KESTREL_SELECT_CASE(14) KESTREL_SELECT_CASE(15) KESTREL_SELECT_CASE(16)
#undef KESTREL_SELECT_CASE
        default: return;
      }
    };
#endif
    for (int x = p.x_begin; x < p.x_end; ++x) {
      const int kmax = std::min(p.D - 1, x - p.margin - p.min_d);
      if (kmax < 0) continue;
      const uint16_t* c = cost + static_cast<size_t>(x) * p.D;
#if defined(KESTREL_STEREO_AVX2)
      if (isa == Isa::kAvx2) {
        if (small) {
          select_small(c, x, kmax, rcost_small);
        } else {
          select_pixel_avx2(c, x, kmax, p, s->rcost16.data(), s->rdisp.data(), out, s->best.data());
        }
        continue;
      }
#endif
      select_pixel_sse2(c, x, kmax, p, s->rcost16.data(), s->rdisp.data(), out, s->best.data());
    }
    finish_lr<uint16_t>(p, s->rdisp.data(), s->best.data(), out);
    return;
  }
#endif
  select_row_scalar(cost, p, out, &s->rcost16, s);
}

void select_row(const int32_t* cost, const SelectParams& p, float* out, SelectScratch* s, Isa) {
  select_row_scalar(cost, p, out, &s->rcost32, s);
}

void select_row(const float* cost, const SelectParams& p, float* out, SelectScratch* s, Isa) {
  select_row_scalar(cost, p, out, &s->rcostf, s);
}

#if defined(KESTREL_STEREO_AVX2)
// 32 pixels per step of census_cs9x7; returns the first column left for the narrower paths.
__attribute__((target("avx2"))) int census_row_avx2(const uint8_t* centre, int PW, int W,
                                                    const std::vector<Pair>& pairs, uint8_t* planes[4],
                                                    size_t out_offset) {
  const __m256i flip = _mm256_set1_epi8(static_cast<char>(0x80)), one = _mm256_set1_epi8(1);
  int x = 0;
  for (; x + 32 <= W; x += 32) {
    __m256i acc[4] = {_mm256_setzero_si256(), _mm256_setzero_si256(), _mm256_setzero_si256(), _mm256_setzero_si256()};
    for (size_t b = 0; b < pairs.size(); ++b) {
      const ptrdiff_t off = static_cast<ptrdiff_t>(pairs[b].dy) * PW + pairs[b].dx;
      const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(centre + x + off));
      const __m256i c = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(centre + x - off));
      const __m256i gt = _mm256_cmpgt_epi8(_mm256_xor_si256(a, flip), _mm256_xor_si256(c, flip));
      __m256i& q = acc[b / 8];
      q = _mm256_or_si256(_mm256_add_epi8(q, q), _mm256_and_si256(gt, one));
    }
    for (int p = 0; p < 4; ++p)
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(planes[p] + out_offset + x), acc[p]);
  }
  return x;
}
#endif

void census_cs9x7(const uint8_t* img, int W, int H, int stride, uint8_t* planes[4], Isa isa) {
  static const std::vector<Pair> pairs = census_pairs();
  // Replicated 4/3-pixel border so every pixel sees a full window.
  const int PW = W + 8 + 16, PH = H + 6;
  thread_local std::vector<uint8_t> pad;  // reused: no per-frame page faults
  pad.resize(static_cast<size_t>(PW) * PH);
  for (int y = 0; y < PH; ++y) {
    const uint8_t* src = img + static_cast<size_t>(std::clamp(y - 3, 0, H - 1)) * stride;
    uint8_t* dst = pad.data() + static_cast<size_t>(y) * PW;
    std::memset(dst, src[0], 4);
    std::memcpy(dst + 4, src, static_cast<size_t>(W));
    std::memset(dst + 4 + W, src[W - 1], static_cast<size_t>(PW - 4 - W));
  }
  auto at = [&](int y, int x) { return pad.data() + static_cast<size_t>(y + 3) * PW + (x + 4); };
  for (int y = 0; y < H; ++y) {
    int x = 0;
#if defined(KESTREL_STEREO_AVX2)
    if (isa == Isa::kAvx2) x = census_row_avx2(at(y, 0), PW, W, pairs, planes, static_cast<size_t>(y) * W);
#endif
#if defined(KESTREL_STEREO_SSE2)
    if (isa != Isa::kScalar) {
      const __m128i flip = _mm_set1_epi8(static_cast<char>(0x80)), one = _mm_set1_epi8(1);
      for (; x + 16 <= W; x += 16) {
        __m128i acc[4] = {_mm_setzero_si128(), _mm_setzero_si128(), _mm_setzero_si128(), _mm_setzero_si128()};
        for (size_t b = 0; b < pairs.size(); ++b) {
          const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(at(y + pairs[b].dy, x + pairs[b].dx)));
          const __m128i c = _mm_loadu_si128(reinterpret_cast<const __m128i*>(at(y - pairs[b].dy, x - pairs[b].dx)));
          const __m128i gt = _mm_cmpgt_epi8(_mm_xor_si128(a, flip), _mm_xor_si128(c, flip));
          __m128i& q = acc[b / 8];
          q = _mm_or_si128(_mm_add_epi8(q, q), _mm_and_si128(gt, one));
        }
        for (int p = 0; p < 4; ++p)
          _mm_storeu_si128(reinterpret_cast<__m128i*>(planes[p] + static_cast<size_t>(y) * W + x), acc[p]);
      }
    }
#endif
    for (; x < W; ++x) {
      uint8_t acc[4] = {0, 0, 0, 0};
      for (size_t b = 0; b < pairs.size(); ++b) {
        const int bit = *at(y + pairs[b].dy, x + pairs[b].dx) > *at(y - pairs[b].dy, x - pairs[b].dx) ? 1 : 0;
        acc[b / 8] = static_cast<uint8_t>((acc[b / 8] << 1) | bit);
      }
      for (int p = 0; p < 4; ++p) planes[p][static_cast<size_t>(y) * W + x] = acc[p];
    }
  }
}

void census_cost_row(const uint8_t* const lplanes[4], const uint8_t* const rrev_planes[4], int W, int D,
                     int min_d, uint8_t* cost, Isa isa) {
  switch (isa) {
#if defined(KESTREL_STEREO_AVX2)
    case Isa::kAvx2: census_cost_row_avx2(lplanes, rrev_planes, W, D, min_d, cost); break;
#endif
#if defined(KESTREL_STEREO_SSE2)
    case Isa::kSse2: census_cost_row_sse2(lplanes, rrev_planes, W, D, min_d, cost); break;
#endif
    default: census_cost_row_scalar(lplanes, rrev_planes, W, D, min_d, cost);
  }
  census_cost_fixup(W, D, min_d, 31, cost);
}

void bt_cost_row(const uint8_t* left, const uint8_t* lmin, const uint8_t* lmax, const uint8_t* rrev,
                 const uint8_t* rrev_min, const uint8_t* rrev_max, int W, int D, int min_d, uint8_t* cost,
                 Isa isa) {
#if defined(KESTREL_STEREO_SSE2)
  if (isa != Isa::kScalar) {
    bt_cost_row_sse2(left, lmin, lmax, rrev, rrev_min, rrev_max, W, D, min_d, cost);
    census_cost_fixup(W, D, min_d, 63, cost);
    return;
  }
#endif
  bt_cost_row_scalar(left, lmin, lmax, rrev, rrev_min, rrev_max, W, D, min_d, cost);
  census_cost_fixup(W, D, min_d, 63, cost);
}

uint8_t sgm_path_step(const uint8_t* c, const uint8_t* lp, uint8_t min_lp, uint8_t* lr, int D, int P1, int P2,
                      uint16_t* sum, bool sum_init, uint8_t* out8, Isa isa) {
  switch (isa) {
#if defined(KESTREL_STEREO_AVX2)
    case Isa::kAvx2: return sgm_path_step_avx2(c, lp, min_lp, lr, D, P1, P2, sum, sum_init, out8);
#endif
#if defined(KESTREL_STEREO_SSE2)
    case Isa::kSse2: return sgm_path_step_sse2(c, lp, min_lp, lr, D, P1, P2, sum, sum_init, out8);
#endif
    default: return sgm_path_step_scalar(c, lp, min_lp, lr, D, P1, P2, sum, sum_init, out8);
  }
}

void sgm_path_row(const PathRowArgs& a, Isa isa) {
#if defined(KESTREL_STEREO_AVX2)
  if (isa == Isa::kAvx2 && a.D % 32 == 0) return sgm_path_row_avx2(a);
#endif
  path_row_generic(a, [&](const uint8_t* c, const uint8_t* lp, uint8_t mlp, uint8_t* lr, uint16_t* sum,
                          uint8_t* out8) {
    return sgm_path_step(c, lp, mlp, lr, a.D, a.P1, a.P2, sum, a.sum_init, out8, isa);
  });
}

void add_u8_to_u16(const uint8_t* a, uint16_t* sum, size_t n, Isa isa) {
  size_t i = 0;
#if defined(KESTREL_STEREO_SSE2)
  if (isa != Isa::kScalar) {
    const __m128i zero = _mm_setzero_si128();
    for (; i + 16 <= n; i += 16) {
      const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + i));
      __m128i* s0 = reinterpret_cast<__m128i*>(sum + i);
      __m128i* s1 = reinterpret_cast<__m128i*>(sum + i + 8);
      _mm_storeu_si128(s0, _mm_add_epi16(_mm_loadu_si128(s0), _mm_unpacklo_epi8(v, zero)));
      _mm_storeu_si128(s1, _mm_add_epi16(_mm_loadu_si128(s1), _mm_unpackhi_epi8(v, zero)));
    }
  }
#endif
  for (; i < n; ++i) sum[i] = static_cast<uint16_t>(sum[i] + a[i]);
}

}  // namespace kestrel::stereo::detail
