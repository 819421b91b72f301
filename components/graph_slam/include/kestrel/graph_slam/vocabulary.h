// Incremental visual vocabulary (bag of words built online, thesis 4.2.1.2 / eq. 4.16).
//
// Every descriptor of a new signature is quantised to its nearest word when the nearest-
// neighbour distance ratio test passes (d1 < nndr_ratio * d2); otherwise it founds a new word.
//
// Search: while the vocabulary has at most exact_search_max_words words, an exact brute-force
// scan (cache-blocked, AVX2+FMA or SSE2 kernel chosen at run time, scalar otherwise; popcount
// for binary descriptors). The exact scan is the default because an approximate search that
// misses the true nearest word makes the ratio test fail and founds a duplicate word: measured
// with FLANN (4 kd-trees, 256 checks) on the bench world, 5x more words and a slower pipeline
// (docs/slam.md). Beyond the limit, a FLANN index (kd-tree forest for float/L2, LSH for
// binary/Hamming) over the words present at the last rebuild, plus the exact scan over the words
// added since; rebuilt when that tail grows past rebuild_fraction of the indexed words.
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
  /// Exact search up to this many words; FLANN beyond (0 = always FLANN once >= 2 words).
  size_t exact_search_max_words = 60000;
  /// Exact-scan kernel: "" = the best this CPU runs (simd_path()); "avx2", "sse2", "scalar" force one.
  std::string kernel;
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
  /// nearest_existing (optional): per row, the nearest word that existed before this call, ratio
  /// test or not (-1 with an empty vocabulary). A place seen again often fails the ratio test
  /// against its own earlier word (repeated texture puts a second word close by) and founds a
  /// new word; loop verification still needs to pair that feature with the earlier one.
  std::vector<int> quantize(const cv::Mat& descriptors, bool add_new_words,
                            std::vector<int>* nearest_existing = nullptr);

  size_t size() const { return count_; }
  bool binary() const { return binary_; }
  int descriptor_type() const { return type_; }
  int descriptor_cols() const { return cols_; }
  /// Row view of word `id` (valid until the next quantize()).
  cv::Mat word(int id) const { return storage_.row(id); }
  /// Bytes held by word storage and index bookkeeping (not FLANN's internal trees).
  size_t memory_bytes() const;
  /// "avx2", "sse2" or "scalar": the kernel the exact scan of float descriptors uses on this CPU.
  static const char* simd_path();
  /// True while searches are exact (no FLANN index in use).
  bool exact() const { return !index_; }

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
/// Squared L2 distances of one query row to `count` consecutive rows of `words` (row stride
/// `cols` floats), written to out[0..count). Uses the kernel reported by simd_path(); `path`
/// forces "avx2", "sse2" or "scalar" (tests; an unsupported path throws std::invalid_argument).
void squared_l2_to_rows(const float* query, const float* words, size_t count, int cols, float* out,
                        const char* path = nullptr);
/// Hamming distance between byte rows.
int hamming_distance(const uint8_t* a, const uint8_t* b, int n);

}  // namespace kestrel::graph_slam
