// Appearance-based loop-closure detection: tf-idf term vectors with an inverted index, and the
// discrete Bayes filter of thesis eqs. 4.14-4.19.
//
// Hypotheses: "no loop" (index -1) and every signature s = 0..t-n-1 (the most recent n
// signatures are never hypotheses, thesis: n = 20). Signatures are the nodes whose images
// entered the dictionary, numbered in insertion order.
// Time evolution (thesis 4.2.1.2):
//   P(-1 | -1) = 0.9,  P(i | -1) = 0.1 / (t - p + 1)   (uniform over the hypotheses)
//   P(-1 | j)  = 0.1,  P(i | j)  = 0.9 * G(i - j) for i = j-2 .. j+2  (discretised Gaussian)
// Likelihood from the similarity s_i of the query to each hypothesis (RTAB-Map style), with
// mean mu and standard deviation sigma over the hypotheses:
//   L(i) = (s_i - mu) / sigma  if s_i >= mu + sigma, else 1;   L(-1) = mu / sigma + 1.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace kestrel::graph_slam {

/// Sparse bag-of-words term vector: (word id, count), sorted by word id.
using TermVector = std::vector<std::pair<int, int>>;
TermVector make_term_vector(const std::vector<int>& word_ids);

/// Inverted index word -> (signature, count) with tf-idf cosine scoring.
class InvertedIndex {
 public:
  /// Adds signature `sig` (must be the next number: size()).
  void add(int sig, const TermVector& terms);
  size_t size() const { return terms_.size(); }
  const TermVector& terms(int sig) const { return terms_.at(sig); }
  /// Cosine similarity in [0, 1] between the tf-idf vector of `query` and every signature
  /// s < limit (others 0). idf = log(N / df) with N = size(). Returns one score per signature.
  std::vector<double> score(const TermVector& query, size_t limit) const;
  size_t memory_bytes() const;

 private:
  std::vector<TermVector> terms_;
  std::vector<int> totals_;                                   // words per signature
  std::map<int, std::vector<std::pair<int, int>>> postings_;  // word -> (sig, count)
};

struct LoopFilterOptions {
  int recent_excluded = 20;            ///< n: the latest signatures that are never hypotheses
  double p_stay_no_loop = 0.9;         ///< P(-1 | -1)
  double p_loop_to_no_loop = 0.1;      ///< P(-1 | j)
  double neighbour_sigma = 1.0;        ///< std of the discretised Gaussian, in signatures
  int neighbour_radius = 2;            ///< i = j-2 .. j+2
  /// Loop probability needed to trigger verification: the posterior mass of the best hypothesis
  /// and its +-neighbour_radius neighbours (they describe the same place). Low on purpose (like
  /// RTAB-Map's 0.11): with several visits the belief splits between them; PnP guards precision.
  double accept_threshold = 0.11;
};

struct LoopFilterResult {
  int best = -1;                 ///< best loop hypothesis (signature), -1 if none
  double best_posterior = 0;     ///< its posterior
  double loop_probability = 0;   ///< posterior mass of best +- neighbour_radius
  double no_loop_posterior = 1;  ///< posterior of "no loop"
  double best_likelihood = 1;
  double best_similarity = 0;
  size_t hypotheses = 0;         ///< loop hypotheses considered
  bool accepted = false;         ///< loop_probability > accept_threshold
};

/// Likelihood of each hypothesis from raw similarities (see file comment); returns L(-1) too.
std::vector<double> similarity_likelihood(const std::vector<double>& similarity, double* no_loop_likelihood);

class LoopClosureFilter {
 public:
  explicit LoopClosureFilter(LoopFilterOptions options = {});
  /// One time step. `similarity[s]` for signatures s = 0..num_signatures-1 (the query itself
  /// excluded); hypotheses are s < num_signatures - recent_excluded, or all s < `locked_prefix`
  /// regardless of recency (signatures of a loaded map while relocalising).
  LoopFilterResult update(const std::vector<double>& similarity, size_t locked_prefix = 0);
  /// Forget the belief (e.g. after relocalisation in a new session).
  void reset();
  const std::vector<double>& posterior() const { return posterior_; }  ///< [0] = no loop
  const LoopFilterOptions& options() const { return options_; }

 private:
  LoopFilterOptions options_;
  std::vector<double> posterior_;  // [0]: no loop, [1 + s]: loop with signature s
};

}  // namespace kestrel::graph_slam
