// Descriptor matching with SIMD distance kernels (see matching.h).
#include "kestrel/features/matching.h"

#include <opencv2/flann.hpp>
#include <opencv2/features2d.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>

#if defined(__SSE2__)
#include <immintrin.h>
#elif defined(__ARM_NEON)
#include <arm_neon.h>
#endif

namespace kestrel::features {
namespace {

// ---------------------------------------------------------------- distance kernels
/// Squared L2 over elements [i, n): the whole scalar kernel, and the SIMD kernels' tail.
inline float l2sq_from(const float* a, const float* b, int i, int n) {
  float s = 0;
  for (; i < n; ++i) {
    const float d = a[i] - b[i];
    s += d * d;
  }
  return s;
}
float l2sq_scalar(const float* a, const float* b, int n) { return l2sq_from(a, b, 0, n); }

/// Hamming distance over 64-bit words with `popcount64` (inlined into each caller, so the
/// popcnt-targeted kernel gets the hardware instruction), bytes for the tail.
template <typename Popcount64>
inline int hamming_words(const uint8_t* a, const uint8_t* b, int n, Popcount64 popcount64) {
  int s = 0;
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    uint64_t x, y;
    std::memcpy(&x, a + i, 8);
    std::memcpy(&y, b + i, 8);
    s += popcount64(x ^ y);
  }
  for (; i < n; ++i) s += __builtin_popcount(unsigned(a[i] ^ b[i]));
  return s;
}

int hamming_scalar(const uint8_t* a, const uint8_t* b, int n) {
  return hamming_words(a, b, n, [](uint64_t v) {  // portable SWAR popcount
    v = v - ((v >> 1) & 0x5555555555555555ULL);
    v = (v & 0x3333333333333333ULL) + ((v >> 2) & 0x3333333333333333ULL);
    v = (v + (v >> 4)) & 0x0F0F0F0F0F0F0F0FULL;
    return int((v * 0x0101010101010101ULL) >> 56);
  });
}

#if defined(__SSE2__)
float l2sq_sse2(const float* a, const float* b, int n) {
  __m128 acc = _mm_setzero_ps();
  int i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m128 d = _mm_sub_ps(_mm_loadu_ps(a + i), _mm_loadu_ps(b + i));
    acc = _mm_add_ps(acc, _mm_mul_ps(d, d));
  }
  alignas(16) float t[4];
  _mm_store_ps(t, acc);
  return t[0] + t[1] + t[2] + t[3] + l2sq_from(a, b, i, n);
}

__attribute__((target("avx2"))) float l2sq_avx2(const float* a, const float* b, int n) {
  __m256 acc = _mm256_setzero_ps();
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 d = _mm256_sub_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(b + i));
    acc = _mm256_add_ps(acc, _mm256_mul_ps(d, d));
  }
  // Fold 8 lanes to 4 and reuse the SSE horizontal sum.
  const __m128 folded = _mm_add_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps(acc, 1));
  alignas(16) float t[4];
  _mm_store_ps(t, folded);
  return t[0] + t[1] + t[2] + t[3] + l2sq_from(a, b, i, n);
}

__attribute__((target("popcnt"))) int hamming_popcnt(const uint8_t* a, const uint8_t* b, int n) {
  return hamming_words(a, b, n, [](uint64_t v) __attribute__((target("popcnt"))) { return int(_mm_popcnt_u64(v)); });
}
#elif defined(__ARM_NEON)
float l2sq_neon(const float* a, const float* b, int n) {
  float32x4_t acc = vdupq_n_f32(0.f);
  int i = 0;
  for (; i + 4 <= n; i += 4) {
    const float32x4_t d = vsubq_f32(vld1q_f32(a + i), vld1q_f32(b + i));
    acc = vmlaq_f32(acc, d, d);
  }
  return vaddvq_f32(acc) + l2sq_from(a, b, i, n);
}
int hamming_neon(const uint8_t* a, const uint8_t* b, int n) {
  int s = 0;
  int i = 0;
  for (; i + 16 <= n; i += 16) s += vaddvq_u8(vcntq_u8(veorq_u8(vld1q_u8(a + i), vld1q_u8(b + i))));
  for (; i < n; ++i) s += __builtin_popcount(unsigned(a[i] ^ b[i]));
  return s;
}
#endif

struct Kernels {
  float (*l2sq)(const float*, const float*, int) = l2sq_scalar;
  int (*hamming)(const uint8_t*, const uint8_t*, int) = hamming_scalar;
  std::string name = "scalar";
  explicit Kernels(bool honour_env = true) {
    if (const char* env = std::getenv("KESTREL_SIMD"); honour_env && env && std::string(env) == "scalar") return;
#if defined(__SSE2__)
    l2sq = l2sq_sse2;
    name = "sse2";
    __builtin_cpu_init();
    if (__builtin_cpu_supports("popcnt")) {
      hamming = hamming_popcnt;
      name = "sse2+popcnt";
    }
    if (__builtin_cpu_supports("avx2")) {
      l2sq = l2sq_avx2;
      name = std::string("avx2") + (hamming == hamming_popcnt ? "+popcnt" : "");
    }
#elif defined(__ARM_NEON)
    l2sq = l2sq_neon;
    hamming = hamming_neon;
    name = "neon";
#endif
  }
};
Kernels& mutable_kernels() {
  static Kernels k;
  return k;
}
const Kernels& kernels() { return mutable_kernels(); }

/// Distance functor over two descriptor matrices. Float: squared L2 internally.
struct Distance {
  const cv::Mat& A;
  const cv::Mat& B;
  bool binary;
  int n;
  Distance(const cv::Mat& a, const cv::Mat& b) : A(a), B(b), binary(a.type() == CV_8U) {
    if (a.type() != b.type() || a.cols != b.cols)
      throw std::invalid_argument("matching: descriptor type/size differ between the two sets");
    if (a.type() != CV_8U && a.type() != CV_32F)
      throw std::invalid_argument("matching: descriptors must be CV_8U or CV_32F");
    n = a.cols;
  }
  float raw(int i, int j) const {
    return binary ? float(kernels().hamming(A.ptr<uint8_t>(i), B.ptr<uint8_t>(j), n))
                  : kernels().l2sq(A.ptr<float>(i), B.ptr<float>(j), n);
  }
  float to_metric(float raw_value) const { return binary ? raw_value : std::sqrt(raw_value); }
  // ratio on the raw scale (squared for L2)
  float ratio_raw(double ratio) const { return binary ? float(ratio) : float(ratio * ratio); }
};

/// Generic constrained matcher: candidates(i, fn) calls fn(j) for every train index j that
/// query i may match. The constraint must be symmetric for the mutual check to be exact.
template <typename Candidates>
std::vector<Match> match_with(const FeatureSet& query, const FeatureSet& train, const MatchOptions& opt,
                              Candidates candidates) {
  std::vector<Match> out;
  if (query.size() == 0 || train.size() == 0) return out;
  if (int(query.size()) != query.descriptors.rows || int(train.size()) != train.descriptors.rows)
    throw std::invalid_argument("matching: keypoint and descriptor counts differ");
  const Distance dist(query.descriptors, train.descriptors);
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<float> best_q(query.size(), inf), second_q(query.size(), inf);
  std::vector<int> arg_q(query.size(), -1);
  std::vector<float> best_t(train.size(), inf);
  std::vector<int> arg_t(train.size(), -1);
  for (int i = 0; i < int(query.size()); ++i) {
    const int ci = query.keypoints[i].class_id;
    candidates(i, [&](int j) {
      if (opt.check_class_id && ci >= 0) {
        const int cj = train.keypoints[j].class_id;
        if (cj >= 0 && cj != ci) return;
      }
      const float d = dist.raw(i, j);
      if (d < best_q[i]) {
        second_q[i] = best_q[i];
        best_q[i] = d;
        arg_q[i] = j;
      } else if (d < second_q[i]) {
        second_q[i] = d;
      }
      if (d < best_t[j]) {
        best_t[j] = d;
        arg_t[j] = i;
      }
    });
  }
  const bool use_ratio = opt.ratio > 0 && opt.ratio < 1;
  const float ratio_raw = dist.ratio_raw(opt.ratio);
  for (int i = 0; i < int(query.size()); ++i) {
    const int j = arg_q[i];
    if (j < 0) continue;
    if (use_ratio && second_q[i] < inf && !(best_q[i] < ratio_raw * second_q[i])) continue;
    if (opt.mutual && arg_t[j] != i) continue;
    const float d = dist.to_metric(best_q[i]);
    if (opt.max_distance > 0 && d > opt.max_distance) continue;
    out.push_back({i, j, d});
  }
  return out;
}

/// Uniform grid over keypoint positions for window queries.
struct Grid {
  float cell;
  int gx = 1, gy = 1;
  std::vector<std::vector<int>> cells;
  Grid(const std::vector<cv::KeyPoint>& kps, float cell_size) : cell(cell_size) {
    float maxx = 1, maxy = 1;
    for (const auto& k : kps) {
      maxx = std::max(maxx, k.pt.x);
      maxy = std::max(maxy, k.pt.y);
    }
    gx = int(maxx / cell) + 1;
    gy = int(maxy / cell) + 1;
    cells.resize(size_t(gx) * gy);
    for (int i = 0; i < int(kps.size()); ++i) {
      const int cx = std::clamp(int(kps[i].pt.x / cell), 0, gx - 1);
      const int cy = std::clamp(int(kps[i].pt.y / cell), 0, gy - 1);
      cells[size_t(cy) * gx + cx].push_back(i);
    }
  }
  template <typename Fn>
  void query(float x0, float y0, float x1, float y1, Fn fn) const {
    const int cx0 = std::clamp(int(std::floor(x0 / cell)), 0, gx - 1), cx1 = std::clamp(int(std::floor(x1 / cell)), 0, gx - 1);
    const int cy0 = std::clamp(int(std::floor(y0 / cell)), 0, gy - 1), cy1 = std::clamp(int(std::floor(y1 / cell)), 0, gy - 1);
    for (int cy = cy0; cy <= cy1; ++cy)
      for (int cx = cx0; cx <= cx1; ++cx)
        for (int j : cells[size_t(cy) * gx + cx]) fn(j);
  }
};

}  // namespace

std::string simd_path() { return kernels().name; }

void set_simd_enabled(bool enabled) {
  if (enabled) {
    mutable_kernels() = Kernels(false);
  } else {
    Kernels& k = mutable_kernels();
    k.l2sq = l2sq_scalar;
    k.hamming = hamming_scalar;
    k.name = "scalar";
  }
}

float descriptor_distance(const cv::Mat& A, int a, const cv::Mat& B, int b) {
  const Distance d(A, B);
  return d.to_metric(d.raw(a, b));
}

std::vector<Match> match_brute_force(const FeatureSet& query, const FeatureSet& train, const MatchOptions& options) {
  const int m = int(train.size());
  return match_with(query, train, options, [m](int, auto&& fn) {
    for (int j = 0; j < m; ++j) fn(j);
  });
}

std::vector<Match> match_flann(const FeatureSet& query, const FeatureSet& train, const MatchOptions& options) {
  std::vector<Match> out;
  if (query.size() < 2 || train.size() < 2) return match_brute_force(query, train, options);
  cv::Ptr<cv::DescriptorMatcher> matcher;
  if (query.binary)
    matcher = cv::makePtr<cv::FlannBasedMatcher>(cv::makePtr<cv::flann::LshIndexParams>(6, 12, 1),
                                                 cv::makePtr<cv::flann::SearchParams>(32));
  else
    matcher = cv::makePtr<cv::FlannBasedMatcher>(cv::makePtr<cv::flann::KDTreeIndexParams>(4),
                                                 cv::makePtr<cv::flann::SearchParams>(32));
  std::vector<std::vector<cv::DMatch>> fwd, bwd;
  matcher->knnMatch(query.descriptors, train.descriptors, fwd, 2);
  std::vector<int> back(train.size(), -1);
  if (options.mutual) {
    cv::Ptr<cv::DescriptorMatcher> rev = matcher->clone(true);
    rev->knnMatch(train.descriptors, query.descriptors, bwd, 1);
    for (const auto& v : bwd)
      if (!v.empty()) back[v[0].queryIdx] = v[0].trainIdx;
  }
  const bool use_ratio = options.ratio > 0 && options.ratio < 1;
  for (const auto& v : fwd) {
    if (v.empty()) continue;
    const auto& b = v[0];
    if (use_ratio && v.size() > 1 && !(b.distance < options.ratio * v[1].distance)) continue;
    if (options.mutual && back[b.trainIdx] != b.queryIdx) continue;
    if (options.max_distance > 0 && b.distance > options.max_distance) continue;
    if (options.check_class_id) {
      const int ci = query.keypoints[b.queryIdx].class_id, cj = train.keypoints[b.trainIdx].class_id;
      if (ci >= 0 && cj >= 0 && ci != cj) continue;
    }
    out.push_back({b.queryIdx, b.trainIdx, b.distance});
  }
  return out;
}

std::vector<Match> match_stereo(const FeatureSet& left, const FeatureSet& right, const StereoMatchOptions& o) {
  if (!(o.max_dy >= 0) || !(o.max_disparity > o.min_disparity))
    throw std::invalid_argument("StereoMatchOptions: max_dy >= 0 and max_disparity > min_disparity required");
  // Right keypoints sorted by row: a query scans only rows within max_dy.
  std::vector<int> by_row(right.size());
  for (int j = 0; j < int(right.size()); ++j) by_row[j] = j;
  std::sort(by_row.begin(), by_row.end(),
            [&](int a, int b) { return right.keypoints[a].pt.y < right.keypoints[b].pt.y; });
  std::vector<float> rows(by_row.size());
  for (size_t k = 0; k < by_row.size(); ++k) rows[k] = right.keypoints[by_row[k]].pt.y;
  return match_with(left, right, o.match, [&](int i, auto&& fn) {
    const cv::Point2f p = left.keypoints[i].pt;
    auto it = std::lower_bound(rows.begin(), rows.end(), float(p.y - o.max_dy));
    for (size_t k = size_t(it - rows.begin()); k < rows.size() && rows[k] <= p.y + o.max_dy; ++k) {
      const int j = by_row[k];
      const double d = p.x - right.keypoints[j].pt.x;
      if (d >= o.min_disparity && d <= o.max_disparity) fn(j);
    }
  });
}

std::vector<Match> match_in_window(const FeatureSet& query, const FeatureSet& train,
                                   const std::vector<cv::Point2f>& predicted, double radius,
                                   const MatchOptions& options) {
  if (predicted.size() != query.size()) throw std::invalid_argument("match_in_window: one prediction per query");
  if (!(radius > 0)) throw std::invalid_argument("match_in_window: radius must be > 0");
  const Grid grid(train.keypoints, float(std::max(8.0, radius)));
  const float r = float(radius), r2 = r * r;
  return match_with(query, train, options, [&](int i, auto&& fn) {
    const cv::Point2f p = predicted[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return;
    grid.query(p.x - r, p.y - r, p.x + r, p.y + r, [&](int j) {
      const cv::Point2f d = train.keypoints[j].pt - p;
      if (d.x * d.x + d.y * d.y <= r2) fn(j);
    });
  });
}

}  // namespace kestrel::features
