#include "kestrel/graph_slam/vocabulary.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#if defined(__SSE2__)
#include <emmintrin.h>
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

const char* IncrementalVocabulary::simd_path() {
#if defined(__SSE2__)
  return "sse2";
#else
  return "scalar";
#endif
}

IncrementalVocabulary::IncrementalVocabulary(VocabularyOptions options) : options_(options) {
  if (!(options_.nndr_ratio > 0 && options_.nndr_ratio <= 1))
    throw std::invalid_argument("vocabulary nndr_ratio must be in (0, 1]");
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
  for (int q = 0; q < n; ++q)
    for (size_t w = indexed_; w < count_; ++w) {
      const int row = static_cast<int>(w);
      const double d = binary_ ? hamming_distance(queries.ptr<uint8_t>(q), storage_.ptr<uint8_t>(row), cols_)
                               : l2_distance(queries.ptr<float>(q), storage_.ptr<float>(row), cols_);
      offer(q, row, d);
    }
}

std::vector<int> IncrementalVocabulary::quantize(const cv::Mat& descriptors, bool add_new_words) {
  std::vector<int> out(descriptors.rows, -1);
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
    const size_t tail = count_ - indexed_;
    if (tail >= options_.min_rebuild_tail && tail > options_.rebuild_fraction * indexed_) rebuild_index();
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
  rebuild_index();
}

}  // namespace kestrel::graph_slam
