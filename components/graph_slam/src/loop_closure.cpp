#include "kestrel/graph_slam/loop_closure.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

namespace kestrel::graph_slam {

TermVector make_term_vector(const std::vector<int>& word_ids) {
  std::vector<int> ids;
  ids.reserve(word_ids.size());
  for (int w : word_ids)
    if (w >= 0) ids.push_back(w);
  std::sort(ids.begin(), ids.end());
  TermVector tv;
  for (size_t i = 0; i < ids.size();) {
    size_t j = i;
    while (j < ids.size() && ids[j] == ids[i]) ++j;
    tv.emplace_back(ids[i], static_cast<int>(j - i));
    i = j;
  }
  return tv;
}

void InvertedIndex::add(int sig, const TermVector& terms) {
  if (sig != static_cast<int>(terms_.size())) throw std::invalid_argument("signatures must be added in order");
  int total = 0;
  for (const auto& [w, c] : terms) {
    postings_[w].emplace_back(sig, c);
    total += c;
  }
  terms_.push_back(terms);
  totals_.push_back(total);
}

std::vector<double> InvertedIndex::score(const TermVector& query, size_t limit) const {
  const size_t n_docs = terms_.size();
  std::vector<double> dot(n_docs, 0.0);
  if (n_docs == 0 || query.empty()) return dot;
  const double N = static_cast<double>(n_docs);
  auto idf = [&](int w) {
    auto it = postings_.find(w);
    const double df = it == postings_.end() ? 0.0 : static_cast<double>(it->second.size());
    return df > 0 ? std::log(N / df) : std::log(N);
  };
  int q_total = 0;
  for (const auto& t : query) q_total += t.second;
  double q_norm2 = 0;
  std::vector<char> touched(n_docs, 0);
  for (const auto& [w, c] : query) {
    const double wi = idf(w);
    const double qv = (static_cast<double>(c) / q_total) * wi;
    q_norm2 += qv * qv;
    auto it = postings_.find(w);
    if (it == postings_.end()) continue;
    for (const auto& [sig, dc] : it->second) {
      if (static_cast<size_t>(sig) >= limit) continue;
      dot[sig] += qv * (static_cast<double>(dc) / totals_[sig]) * wi;
      touched[sig] = 1;
    }
  }
  if (q_norm2 <= 0) return std::vector<double>(n_docs, 0.0);
  for (size_t s = 0; s < n_docs; ++s) {
    if (!touched[s] || dot[s] <= 0) {
      dot[s] = 0;
      continue;
    }
    double d_norm2 = 0;
    for (const auto& [w, c] : terms_[s]) {
      const double v = (static_cast<double>(c) / totals_[s]) * idf(w);
      d_norm2 += v * v;
    }
    dot[s] = d_norm2 > 0 ? dot[s] / std::sqrt(q_norm2 * d_norm2) : 0.0;
  }
  return dot;
}

size_t InvertedIndex::memory_bytes() const {
  size_t bytes = 0;
  for (const auto& t : terms_) bytes += t.capacity() * sizeof(t[0]) + sizeof(t);
  for (const auto& [w, p] : postings_) bytes += p.capacity() * sizeof(p[0]) + sizeof(p) + 48;  // map node
  return bytes + totals_.capacity() * sizeof(int);
}

std::vector<double> similarity_likelihood(const std::vector<double>& similarity, double* no_loop_likelihood) {
  std::vector<double> L(similarity.size(), 1.0);
  *no_loop_likelihood = 1.0;
  if (similarity.empty()) return L;
  double mean = 0;
  for (double s : similarity) mean += s;
  mean /= similarity.size();
  double var = 0;
  for (double s : similarity) var += (s - mean) * (s - mean);
  const double sigma = std::sqrt(var / similarity.size());
  if (sigma <= 1e-12) return L;
  for (size_t i = 0; i < similarity.size(); ++i)
    if (similarity[i] >= mean + sigma) L[i] = (similarity[i] - mean) / sigma;
  *no_loop_likelihood = mean / sigma + 1.0;
  return L;
}

LoopClosureFilter::LoopClosureFilter(LoopFilterOptions options) : options_(options) {
  if (options_.recent_excluded < 0) throw std::invalid_argument("recent_excluded must be >= 0");
  if (!(options_.p_stay_no_loop > 0 && options_.p_stay_no_loop < 1) ||
      !(options_.p_loop_to_no_loop > 0 && options_.p_loop_to_no_loop < 1))
    throw std::invalid_argument("transition probabilities must be in (0, 1)");
  reset();
}

void LoopClosureFilter::reset() { posterior_.assign(1, 1.0); }

LoopFilterResult LoopClosureFilter::update(const std::vector<double>& similarity, size_t locked_prefix) {
  LoopFilterResult r;
  const long recent_limit = static_cast<long>(similarity.size()) - options_.recent_excluded;
  const size_t n_hyp =
      std::min(similarity.size(), std::max(static_cast<size_t>(std::max(recent_limit, 0L)), locked_prefix));
  r.hypotheses = n_hyp;
  if (n_hyp == 0) {
    posterior_.assign(1, 1.0);
    r.no_loop_posterior = 1.0;
    return r;
  }
  // Previous belief, extended with zero mass for hypotheses that became eligible just now.
  std::vector<double> prev(1 + n_hyp, 0.0);
  for (size_t k = 0; k < std::min(prev.size(), posterior_.size()); ++k) prev[k] = posterior_[k];
  const double prev_loop_mass = std::max(0.0, 1.0 - prev[0]);

  // Prediction: belief = sum_j P(C_t | C_{t-1} = j) P(C_{t-1} = j).
  std::vector<double> prior(1 + n_hyp, 0.0);
  prior[0] = options_.p_stay_no_loop * prev[0] + options_.p_loop_to_no_loop * prev_loop_mass;
  const double uniform = (1.0 - options_.p_stay_no_loop) * prev[0] / static_cast<double>(n_hyp);
  for (size_t i = 0; i < n_hyp; ++i) prior[1 + i] = uniform;
  const int R = options_.neighbour_radius;
  std::vector<double> kernel(2 * R + 1);
  for (int k = -R; k <= R; ++k)
    kernel[k + R] = std::exp(-0.5 * k * k / (options_.neighbour_sigma * options_.neighbour_sigma));
  for (size_t j = 0; j < n_hyp; ++j) {
    const double pj = prev[1 + j];
    if (pj <= 0) continue;
    double norm = 0;
    for (int k = -R; k <= R; ++k) {
      const long i = static_cast<long>(j) + k;
      if (i >= 0 && i < static_cast<long>(n_hyp)) norm += kernel[k + R];
    }
    for (int k = -R; k <= R; ++k) {
      const long i = static_cast<long>(j) + k;
      if (i >= 0 && i < static_cast<long>(n_hyp))
        prior[1 + i] += (1.0 - options_.p_loop_to_no_loop) * pj * kernel[k + R] / norm;
    }
  }
  // Update with the likelihood of the current observation.
  std::vector<double> sims(similarity.begin(), similarity.begin() + n_hyp);
  double l_no = 1;
  const std::vector<double> L = similarity_likelihood(sims, &l_no);
  std::vector<double> post(1 + n_hyp);
  post[0] = prior[0] * l_no;
  double total = post[0];
  for (size_t i = 0; i < n_hyp; ++i) {
    post[1 + i] = prior[1 + i] * L[i];
    total += post[1 + i];
  }
  for (double& p : post) p /= total;
  posterior_ = post;
  r.no_loop_posterior = post[0];
  for (size_t i = 0; i < n_hyp; ++i)
    if (post[1 + i] > r.best_posterior) {
      r.best_posterior = post[1 + i];
      r.best = static_cast<int>(i);
    }
  if (r.best >= 0) {
    r.best_likelihood = L[r.best];
    r.best_similarity = sims[r.best];
  }
  if (r.best >= 0)
    for (int k = -R; k <= R; ++k) {
      const long i = static_cast<long>(r.best) + k;
      if (i >= 0 && i < static_cast<long>(n_hyp)) r.loop_probability += post[1 + i];
    }
  r.accepted = r.best >= 0 && r.loop_probability > options_.accept_threshold;
  return r;
}

}  // namespace kestrel::graph_slam
