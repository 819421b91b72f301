#include "kestrel/graph_slam/vocabulary.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define KESTREL_VOCAB_X86 1
#endif

namespace kestrel::graph_slam {

float l2_distance(const float* a, const float* b, int n) {
  int i = 0;
  float sum = 0.f;
#if defined(__SSE2__)
  __m128 acc = _mm_setzero_ps();
  for (; i + 4 <= n; i += 4) {
    const __m128 d = _mm_sub_ps(_mm_loadu_ps(a + i), _mm_loadu_ps(b + i));
    acc = _mm_add_ps(acc, _mm_mul_ps(d, d));
  }
  alignas(16) float lanes[4];
  _mm_store_ps(lanes, acc);
  sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
#endif
  for (; i < n; ++i) {
    const float d = a[i] - b[i];
    sum += d * d;
  }
  return std::sqrt(sum);
}

int hamming_distance(const uint8_t* a, const uint8_t* b, int n) {
  int d = 0, i = 0;
  for (; i + 8 <= n; i += 8) {
    uint64_t x, y;
    std::memcpy(&x, a + i, 8);
    std::memcpy(&y, b + i, 8);
    d += __builtin_popcountll(x ^ y);
  }
  for (; i < n; ++i) d += __builtin_popcount(static_cast<unsigned>(a[i] ^ b[i]));
  return d;
}

namespace {

void squared_l2_scalar(const float* q, const float* words, size_t count, int cols, float* out) {
  for (size_t r = 0; r < count; ++r) {
    const float* w = words + r * cols;
    float sum = 0.f;
    for (int i = 0; i < cols; ++i) {
      const float d = q[i] - w[i];
      sum += d * d;
    }
    out[r] = sum;
  }
}

#if defined(__SSE2__)
void squared_l2_sse2(const float* q, const float* words, size_t count, int cols, float* out) {
  for (size_t r = 0; r < count; ++r) {
    const float* w = words + r * cols;
    __m128 acc0 = _mm_setzero_ps(), acc1 = _mm_setzero_ps();
    int i = 0;
    for (; i + 8 <= cols; i += 8) {
      const __m128 d0 = _mm_sub_ps(_mm_loadu_ps(q + i), _mm_loadu_ps(w + i));
      const __m128 d1 = _mm_sub_ps(_mm_loadu_ps(q + i + 4), _mm_loadu_ps(w + i + 4));
      acc0 = _mm_add_ps(acc0, _mm_mul_ps(d0, d0));
      acc1 = _mm_add_ps(acc1, _mm_mul_ps(d1, d1));
    }
    alignas(16) float lanes[4];
    _mm_store_ps(lanes, _mm_add_ps(acc0, acc1));
    float sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    for (; i < cols; ++i) {
      const float d = q[i] - w[i];
      sum += d * d;
    }
    out[r] = sum;
  }
}
#endif

#if defined(KESTREL_VOCAB_X86)
// Four word rows per pass share every query load; the four sums are reduced together.
__attribute__((target("avx2,fma"))) void squared_l2_avx2(const float* q, const float* words, size_t count, int cols,
                                                         float* out) {
  const int vec_end = cols & ~7;
  size_t r = 0;
  for (; r + 4 <= count; r += 4) {
    const float* w0 = words + r * cols;
    const float* w1 = w0 + cols;
    const float* w2 = w1 + cols;
    const float* w3 = w2 + cols;
    __m256 a0 = _mm256_setzero_ps(), a1 = _mm256_setzero_ps(), a2 = _mm256_setzero_ps(), a3 = _mm256_setzero_ps();
    for (int i = 0; i < vec_end; i += 8) {
      const __m256 qv = _mm256_loadu_ps(q + i);
      const __m256 d0 = _mm256_sub_ps(qv, _mm256_loadu_ps(w0 + i));
      const __m256 d1 = _mm256_sub_ps(qv, _mm256_loadu_ps(w1 + i));
      const __m256 d2 = _mm256_sub_ps(qv, _mm256_loadu_ps(w2 + i));
      const __m256 d3 = _mm256_sub_ps(qv, _mm256_loadu_ps(w3 + i));
      a0 = _mm256_fmadd_ps(d0, d0, a0);
      a1 = _mm256_fmadd_ps(d1, d1, a1);
      a2 = _mm256_fmadd_ps(d2, d2, a2);
      a3 = _mm256_fmadd_ps(d3, d3, a3);
    }
    // hadd pairs: (a0,a1) and (a2,a3), then fold the 128-bit halves: lane k = sum of row k.
    const __m256 h01 = _mm256_hadd_ps(a0, a1), h23 = _mm256_hadd_ps(a2, a3);
    const __m256 h = _mm256_hadd_ps(h01, h23);
    __m128 sums = _mm_add_ps(_mm256_castps256_ps128(h), _mm256_extractf128_ps(h, 1));
    alignas(16) float lanes[4];
    _mm_store_ps(lanes, sums);
    for (int i = vec_end; i < cols; ++i) {
      const float d0 = q[i] - w0[i], d1 = q[i] - w1[i], d2 = q[i] - w2[i], d3 = q[i] - w3[i];
      lanes[0] += d0 * d0;
      lanes[1] += d1 * d1;
      lanes[2] += d2 * d2;
      lanes[3] += d3 * d3;
    }
    out[r] = lanes[0];
    out[r + 1] = lanes[1];
    out[r + 2] = lanes[2];
    out[r + 3] = lanes[3];
  }
  if (r < count) {
#if defined(__SSE2__)
    squared_l2_sse2(q, words + r * cols, count - r, cols, out + r);
#else
    squared_l2_scalar(q, words + r * cols, count - r, cols, out + r);
#endif
  }
}

bool cpu_has_avx2_fma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}
#endif

using SquaredL2Kernel = void (*)(const float*, const float*, size_t, int, float*);

SquaredL2Kernel kernel_for(const std::string& path) {
  if (path == "scalar") return squared_l2_scalar;
#if defined(__SSE2__)
  if (path == "sse2") return squared_l2_sse2;
#endif
#if defined(KESTREL_VOCAB_X86)
  if (path == "avx2" && cpu_has_avx2_fma()) return squared_l2_avx2;
#endif
  throw std::invalid_argument("squared L2 kernel '" + path + "' is not available on this CPU/build");
}

}  // namespace

const char* IncrementalVocabulary::simd_path() {
#if defined(KESTREL_VOCAB_X86)
  if (cpu_has_avx2_fma()) return "avx2";
#endif
#if defined(__SSE2__)
  return "sse2";
#else
  return "scalar";
#endif
}

void squared_l2_to_rows(const float* query, const float* words, size_t count, int cols, float* out,
                        const char* path) {
  static const SquaredL2Kernel best = kernel_for(IncrementalVocabulary::simd_path());
  (path ? kernel_for(path) : best)(query, words, count, cols, out);
}

IncrementalVocabulary::IncrementalVocabulary(VocabularyOptions options) : options_(options) {
  if (!(options_.nndr_ratio > 0 && options_.nndr_ratio <= 1))
    throw std::invalid_argument("vocabulary nndr_ratio must be in (0, 1]");
  if (!options_.kernel.empty()) kernel_for(options_.kernel);  // unknown / unsupported: fail now, not mid-flight
}
IncrementalVocabulary::~IncrementalVocabulary() = default;
IncrementalVocabulary::IncrementalVocabulary(IncrementalVocabulary&&) noexcept = default;
IncrementalVocabulary& IncrementalVocabulary::operator=(IncrementalVocabulary&&) noexcept = default;

size_t IncrementalVocabulary::memory_bytes() const {
  return storage_.empty() ? 0 : storage_.total() * storage_.elemSize();
}

void IncrementalVocabulary::ensure_capacity(size_t rows) {
  if (!storage_.empty() && static_cast<size_t>(storage_.rows) >= rows) return;
  size_t cap = storage_.empty() ? 1024 : static_cast<size_t>(storage_.rows);
  while (cap < rows) cap *= 2;
  cv::Mat grown(static_cast<int>(cap), cols_, type_);
  if (count_ > 0) storage_.rowRange(0, static_cast<int>(count_)).copyTo(grown.rowRange(0, static_cast<int>(count_)));
  storage_ = grown;
  // The FLANN index points into the old buffer: it must be rebuilt over the new one.
  if (indexed_ > 0) rebuild_index();
}

void IncrementalVocabulary::rebuild_index() {
  index_.reset();
  indexed_ = count_;
  if (indexed_ < 2) {
    indexed_ = 0;
    return;
  }
  const cv::Mat view = storage_.rowRange(0, static_cast<int>(indexed_));
  if (binary_)
    index_ = std::make_unique<cv::flann::Index>(view, cv::flann::LshIndexParams(8, 16, 1),
                                                cvflann::FLANN_DIST_HAMMING);
  else
    index_ = std::make_unique<cv::flann::Index>(view, cv::flann::KDTreeIndexParams(options_.kdtree_trees),
                                                cvflann::FLANN_DIST_L2);
  ++rebuilds_;
}

void IncrementalVocabulary::nearest_two(const cv::Mat& queries, std::vector<int>* best, std::vector<double>* d1,
                                        std::vector<double>* d2) {
  const int n = queries.rows;
  best->assign(n, -1);
  d1->assign(n, std::numeric_limits<double>::infinity());
  d2->assign(n, std::numeric_limits<double>::infinity());
  auto offer = [&](int q, int id, double d) {
    if (d < (*d1)[q]) {
      (*d2)[q] = (*d1)[q];
      (*d1)[q] = d;
      (*best)[q] = id;
    } else if (d < (*d2)[q]) {
      (*d2)[q] = d;
    }
  };
  if (index_ && indexed_ >= 2) {
    // One batched FLANN query for the whole signature.
    cv::Mat idx(n, 2, CV_32S), dist(n, 2, binary_ ? CV_32S : CV_32F);
    index_->knnSearch(queries, idx, dist, 2, cv::flann::SearchParams(options_.search_checks));
    for (int q = 0; q < n; ++q)
      for (int k = 0; k < 2; ++k) {
        const int id = idx.at<int>(q, k);
        if (id < 0 || static_cast<size_t>(id) >= indexed_) continue;
        // FLANN reports squared L2 for float data, Hamming counts for binary data.
        const double d =
            binary_ ? static_cast<double>(dist.at<int>(q, k)) : std::sqrt(std::max(0.f, dist.at<float>(q, k)));
        offer(q, id, d);
      }
  }
  // Exact scan of the words not in the index (all of them in exact mode).
  const size_t begin = index_ ? indexed_ : 0;
  if (binary_) {
    for (int q = 0; q < n; ++q)
      for (size_t w = begin; w < count_; ++w) {
        const int row = static_cast<int>(w);
        offer(q, row, hamming_distance(queries.ptr<uint8_t>(q), storage_.ptr<uint8_t>(row), cols_));
      }
    return;
  }
  // Blocks of words small enough to stay in L2 while every query passes over them, so each word
  // is read from memory once per signature instead of once per query. Top two kept squared.
  constexpr size_t kBlock = 512;
  const char* forced = options_.kernel.empty() ? nullptr : options_.kernel.c_str();
  std::vector<float> dist(kBlock);
  std::vector<float> s1(n, std::numeric_limits<float>::infinity()), s2(n, std::numeric_limits<float>::infinity());
  std::vector<int> id1(n, -1), id2(n, -1);
  for (size_t b = begin; b < count_; b += kBlock) {
    const size_t m = std::min(kBlock, count_ - b);
    const float* block = storage_.ptr<float>(static_cast<int>(b));
    for (int q = 0; q < n; ++q) {
      squared_l2_to_rows(queries.ptr<float>(q), block, m, cols_, dist.data(), forced);
      float b1 = s1[q], b2 = s2[q];
      for (size_t k = 0; k < m; ++k) {
        const float d = dist[k];
        if (d >= b2) continue;
        if (d < b1) {
          b2 = b1;
          id2[q] = id1[q];
          b1 = d;
          id1[q] = static_cast<int>(b + k);
        } else {
          b2 = d;
          id2[q] = static_cast<int>(b + k);
        }
      }
      s1[q] = b1;
      s2[q] = b2;
    }
  }
  for (int q = 0; q < n; ++q) {
    if (id1[q] >= 0) offer(q, id1[q], std::sqrt(static_cast<double>(s1[q])));
    if (id2[q] >= 0) offer(q, id2[q], std::sqrt(static_cast<double>(s2[q])));
  }
}

std::vector<int> IncrementalVocabulary::quantize(const cv::Mat& descriptors, bool add_new_words,
                                                 std::vector<int>* nearest_existing) {
  std::vector<int> out(descriptors.rows, -1);
  if (nearest_existing) nearest_existing->assign(descriptors.rows, -1);
  if (descriptors.empty()) return out;
  if (descriptors.type() != CV_32F && descriptors.type() != CV_8U)
    throw std::invalid_argument("descriptors must be CV_32F or CV_8U rows");
  if (type_ < 0) {
    type_ = descriptors.type();
    cols_ = descriptors.cols;
    binary_ = type_ == CV_8U;
  } else if (descriptors.type() != type_ || descriptors.cols != cols_) {
    throw std::invalid_argument("descriptor type/width differs from the vocabulary's");
  }
  const cv::Mat desc = descriptors.isContinuous() ? descriptors : descriptors.clone();
  if (!binary_ && !cv::checkRange(desc)) throw std::invalid_argument("descriptor rows have NaN/Inf values");
  std::vector<int> new_rows, best;
  std::vector<double> d1, d2;
  nearest_two(desc, &best, &d1, &d2);
  if (nearest_existing) *nearest_existing = best;
  for (int r = 0; r < desc.rows; ++r) {
    if (best[r] >= 0 && std::isfinite(d2[r]) && d1[r] < options_.nndr_ratio * d2[r])
      out[r] = best[r];
    else if (best[r] >= 0 && !std::isfinite(d2[r]) && d1[r] == 0.0)
      out[r] = best[r];
    else
      new_rows.push_back(r);
  }
  // New words are added after the whole signature is quantised, so that descriptors of one
  // image never vote for each other.
  if (add_new_words && !new_rows.empty()) {
    ensure_capacity(count_ + new_rows.size());
    for (int r : new_rows) {
      desc.row(r).copyTo(storage_.row(static_cast<int>(count_)));
      out[r] = static_cast<int>(count_++);
    }
    if (count_ > options_.exact_search_max_words) {
      const size_t tail = count_ - indexed_;
      if (!index_ || (tail >= options_.min_rebuild_tail && tail > options_.rebuild_fraction * indexed_))
        rebuild_index();
    }
  }
  return out;
}

void IncrementalVocabulary::set_words(const cv::Mat& words) {
  storage_.release();
  index_.reset();
  count_ = indexed_ = 0;
  if (words.empty()) return;
  type_ = words.type();
  cols_ = words.cols;
  binary_ = type_ == CV_8U;
  ensure_capacity(words.rows);
  words.copyTo(storage_.rowRange(0, words.rows));
  count_ = words.rows;
  if (count_ > options_.exact_search_max_words) rebuild_index();
}

}  // namespace kestrel::graph_slam
