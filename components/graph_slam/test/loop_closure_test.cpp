#include <gtest/gtest.h>

#include <random>

#include "kestrel/graph_slam/loop_closure.h"
#include "kestrel/graph_slam/vocabulary.h"

using namespace kestrel::graph_slam;

TEST(LoopFilter, DetectsRevisitAndStaysQuietOnNewPlaces) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> noise(0.0, 0.05);
  LoopClosureFilter filter;
  int false_accepts = 0, revisit_accepts = 0, revisit_correct = 0;
  for (int t = 0; t < 100; ++t) {
    std::vector<double> sim(t);
    for (auto& s : sim) s = noise(rng);
    const bool revisit = t >= 60;
    if (revisit) {
      const int place = t - 60;  // re-flying the first part of the route
      sim[place] = 0.7;
      if (place > 0) sim[place - 1] = 0.35;
      if (place + 1 < t) sim[place + 1] = 0.35;
    }
    const LoopFilterResult r = filter.update(sim);
    if (!revisit && r.accepted) ++false_accepts;
    if (revisit && r.accepted) {
      ++revisit_accepts;
      if (std::abs(r.best - (t - 60)) <= 1) ++revisit_correct;
    }
    // The most recent n = 20 signatures are never hypotheses.
    EXPECT_EQ(r.hypotheses, static_cast<size_t>(std::max(0, t - 20)));
  }
  EXPECT_EQ(false_accepts, 0);
  EXPECT_GE(revisit_accepts, 30);
  EXPECT_EQ(revisit_correct, revisit_accepts);
}

TEST(LoopFilter, TransitionKeepsBeliefOnNeighbours) {
  LoopClosureFilter filter;
  std::vector<double> sim(50, 0.01);
  sim[10] = 0.9;
  filter.update(sim);
  // Next step: flat similarity. The belief must spread to 9..11 (Gaussian) and leak to "no loop".
  std::vector<double> flat(51, 0.01);
  const LoopFilterResult r = filter.update(flat);
  const auto& p = filter.posterior();
  EXPECT_GT(p[1 + 10], p[1 + 9]);
  EXPECT_GT(p[1 + 9], p[1 + 5]);
  EXPECT_NEAR(p[1 + 9], p[1 + 11], 1e-12);
  EXPECT_GT(r.no_loop_posterior, 0.0);
  double total = 0;
  for (double v : p) total += v;
  EXPECT_NEAR(total, 1.0, 1e-12);
}

TEST(LoopFilter, LikelihoodFollowsMeanPlusSigmaRule) {
  double l_no = 0;
  const auto L = similarity_likelihood({0.1, 0.1, 0.1, 0.9}, &l_no);
  const double mean = 0.3, sigma = std::sqrt((3 * 0.04 + 0.36) / 4);
  EXPECT_DOUBLE_EQ(L[0], 1.0);
  EXPECT_NEAR(L[3], (0.9 - mean) / sigma, 1e-12);
  EXPECT_NEAR(l_no, mean / sigma + 1, 1e-12);
}

TEST(InvertedIndex, CosineOfTfIdf) {
  InvertedIndex index;
  index.add(0, make_term_vector({1, 2, 3, 3}));
  index.add(1, make_term_vector({4, 5, 6}));
  index.add(2, make_term_vector({1, 2, 3, 3}));
  const auto s = index.score(make_term_vector({1, 2, 3, 3}), 3);
  EXPECT_NEAR(s[0], 1.0, 1e-12);
  EXPECT_NEAR(s[2], 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(s[1], 0.0);
  const auto limited = index.score(make_term_vector({1, 2, 3, 3}), 1);
  EXPECT_DOUBLE_EQ(limited[2], 0.0);
}

TEST(Vocabulary, RequantisingSeenDescriptorsCreatesNoWords) {
  std::mt19937 rng(2);
  std::normal_distribution<float> g(0, 1);
  IncrementalVocabulary vocab;
  std::vector<cv::Mat> images;
  std::vector<std::vector<int>> assigned;
  for (int i = 0; i < 12; ++i) {
    cv::Mat d(200, 64, CV_32F);
    for (int r = 0; r < d.rows; ++r) {
      for (int c = 0; c < 64; ++c) d.at<float>(r, c) = g(rng);
      cv::normalize(d.row(r), d.row(r));
    }
    images.push_back(d);
    assigned.push_back(vocab.quantize(d, true));
  }
  const size_t words = vocab.size();
  EXPECT_GE(words, 2390u);  // random descriptors: (almost) every one founds a word
  EXPECT_GT(vocab.rebuilds(), 0u);  // FLANN index path exercised
  // Noisy re-observations map back onto the words they came from.
  int same = 0;
  for (int i = 0; i < 12; ++i) {
    cv::Mat noisy = images[i].clone();
    for (int r = 0; r < noisy.rows; ++r) {
      for (int c = 0; c < 64; ++c) noisy.at<float>(r, c) += 0.03f * g(rng);
      cv::normalize(noisy.row(r), noisy.row(r));
    }
    const auto ids = vocab.quantize(noisy, false);
    for (int r = 0; r < noisy.rows; ++r) same += ids[r] == assigned[i][r];
  }
  EXPECT_EQ(vocab.size(), words);
  EXPECT_GT(same, 2400 * 95 / 100);
  EXPECT_THROW(vocab.quantize(cv::Mat(3, 32, CV_8U, cv::Scalar(1)), true), std::invalid_argument);
}

TEST(Vocabulary, BinaryDescriptorsUseHamming) {
  std::mt19937 rng(3);
  IncrementalVocabulary vocab;
  cv::Mat d(300, 32, CV_8U);
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < 32; ++c) d.at<uint8_t>(r, c) = static_cast<uint8_t>(rng() & 0xff);
  vocab.quantize(d, true);
  const auto ids = vocab.quantize(d, false);
  int same = 0;
  for (int r = 0; r < d.rows; ++r) same += ids[r] == r;
  EXPECT_GT(same, 290);
  EXPECT_EQ(hamming_distance(d.ptr<uint8_t>(0), d.ptr<uint8_t>(0), 32), 0);
}

TEST(Vocabulary, SimdKernelMatchesScalarDefinition) {
  std::vector<float> a(67), b(67);
  double ref = 0;
  for (int i = 0; i < 67; ++i) {
    a[i] = 0.1f * i;
    b[i] = 0.05f * (67 - i);
    ref += (a[i] - b[i]) * (a[i] - b[i]);
  }
  EXPECT_NEAR(l2_distance(a.data(), b.data(), 67), std::sqrt(ref), 1e-4);
  const std::string path = IncrementalVocabulary::simd_path();
  EXPECT_TRUE(path == "sse2" || path == "scalar");
}
