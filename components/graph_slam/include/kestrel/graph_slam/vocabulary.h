// Incremental visual vocabulary (bag of words built online, thesis 4.2.1.2 / eq. 4.16).
//
// Every descriptor of a new signature is quantised to its nearest word when the nearest-
// neighbour distance ratio test passes (d1 < nndr_ratio * d2); otherwise it founds a new word.
// Words are searched in a FLANN index (kd-tree forest for float/L2 descriptors, LSH for
// binary/Hamming descriptors) over the words present at the last rebuild, plus a linear
// scan over the words added since (SSE2 kernel for L2 when available, scalar otherwise).
// The index is rebuilt when the unindexed tail grows past rebuild_fraction of the indexed words.
//
// Descriptor rows: CV_32F (L2 distance) or CV_8U (Hamming). All rows must share type and width.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/flann.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace kestrel::graph_slam {

struct VocabularyOptions {
  double nndr_ratio = 0.8;       ///< nearest / second-nearest distance ratio to accept a word
  int kdtree_trees = 4;          ///< FLANN randomised kd-trees (float descriptors)
  int search_checks = 256;       ///< FLANN leaf checks per query
  size_t min_rebuild_tail = 256; ///< never rebuild for fewer unindexed words than this
  double rebuild_fraction = 0.15;///< rebuild when tail > fraction * indexed words
};

class IncrementalVocabulary {
 public:
  explicit IncrementalVocabulary(VocabularyOptions options = {});
  ~IncrementalVocabulary();
  IncrementalVocabulary(IncrementalVocabulary&&) noexcept;
  IncrementalVocabulary& operator=(IncrementalVocabulary&&) noexcept;

  /// Word id per descriptor row. With add_new_words == false, rows failing the ratio test get -1
  /// (localisation mode: the dictionary stays fixed). Throws std::invalid_argument when the type
  /// or width differs from the words already stored.
  std::vector<int> quantize(const cv::Mat& descriptors, bool add_new_words);

  size_t size() const { return count_; }
  bool binary() const { return binary_; }
  int descriptor_type() const { return type_; }
  int descriptor_cols() const { return cols_; }
  /// Row view of word `id` (valid until the next quantize()).
  cv::Mat word(int id) const { return storage_.row(id); }
  /// Bytes held by word storage and index bookkeeping (not FLANN's internal trees).
  size_t memory_bytes() const;
  /// "sse2" or "scalar": the kernel used for the linear scan of float descriptors.
  static const char* simd_path();

  /// Rebuilds from stored words (used after loading a map).
  void set_words(const cv::Mat& words);
  cv::Mat words() const { return storage_.rowRange(0, static_cast<int>(count_)).clone(); }
  /// Rebuild count since construction (for statistics).
  size_t rebuilds() const { return rebuilds_; }

 private:
  void ensure_capacity(size_t rows);
  void rebuild_index();
  void nearest_two(const cv::Mat& queries, std::vector<int>* best, std::vector<double>* d1,
                   std::vector<double>* d2);

  VocabularyOptions options_;
  cv::Mat storage_;  // capacity rows; first count_ rows are words
  size_t count_ = 0;
  size_t indexed_ = 0;
  int type_ = -1;
  int cols_ = 0;
  bool binary_ = false;
  size_t rebuilds_ = 0;
  std::unique_ptr<cv::flann::Index> index_;
};

/// L2 distance between float rows (n floats); dispatches to SSE2 when compiled in.
float l2_distance(const float* a, const float* b, int n);
/// Hamming distance between byte rows.
int hamming_distance(const uint8_t* a, const uint8_t* b, int n);

}  // namespace kestrel::graph_slam
