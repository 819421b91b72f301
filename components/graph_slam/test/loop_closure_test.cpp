#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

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

// Runs with the exact search (default) and with the FLANN index from the first words.
void check_requantisation(const VocabularyOptions& options, bool expect_flann) {
  std::mt19937 rng(2);
  std::normal_distribution<float> g(0, 1);
  IncrementalVocabulary vocab(options);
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
  if (expect_flann) {
    EXPECT_GT(vocab.rebuilds(), 0u);  // FLANN index path exercised
    EXPECT_FALSE(vocab.exact());
  } else {
    EXPECT_EQ(vocab.rebuilds(), 0u);
    EXPECT_TRUE(vocab.exact());
  }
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

TEST(Vocabulary, RequantisingSeenDescriptorsCreatesNoWordsExactSearch) { check_requantisation({}, false); }

TEST(Vocabulary, RequantisingSeenDescriptorsCreatesNoWordsFlannIndex) {
  VocabularyOptions o;
  o.exact_search_max_words = 0;
  check_requantisation(o, true);
}

TEST(Vocabulary, SwitchesToTheIndexPastTheExactLimit) {
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0, 1);
  VocabularyOptions o;
  o.exact_search_max_words = 500;
  IncrementalVocabulary vocab(o);
  cv::Mat d(300, 64, CV_32F);
  for (int round = 0; round < 2; ++round) {
    for (int r = 0; r < d.rows; ++r)
      for (int c = 0; c < 64; ++c) d.at<float>(r, c) = g(rng);
    vocab.quantize(d, true);
    EXPECT_EQ(vocab.exact(), round == 0) << "round " << round << ", " << vocab.size() << " words";
  }
  const auto ids = vocab.quantize(d, false);  // the last image's own words, now through the index
  int same = 0;
  for (int r = 0; r < d.rows; ++r) same += ids[r] == static_cast<int>(vocab.size()) - d.rows + r;
  EXPECT_GT(same, 290);
}

// The exact search must return the true nearest word: every query equals one stored word plus
// tiny noise, and the nearest by the scalar definition is what quantize() reports.
TEST(Vocabulary, ExactSearchFindsTheTrueNearestWord) {
  std::mt19937 rng(9);
  std::normal_distribution<float> g(0, 1);
  IncrementalVocabulary vocab;
  cv::Mat words(3000, 64, CV_32F);
  for (int r = 0; r < words.rows; ++r)
    for (int c = 0; c < 64; ++c) words.at<float>(r, c) = g(rng);
  vocab.set_words(words);
  ASSERT_TRUE(vocab.exact());
  cv::Mat q(200, 64, CV_32F);
  std::vector<int> truth(q.rows);
  for (int r = 0; r < q.rows; ++r) {
    const int src = static_cast<int>(rng() % words.rows);
    for (int c = 0; c < 64; ++c) q.at<float>(r, c) = words.at<float>(src, c) + 0.05f * g(rng);
    double best = 1e30;
    for (int w = 0; w < words.rows; ++w) {
      double s = 0;
      for (int c = 0; c < 64; ++c) s += std::pow(q.at<float>(r, c) - words.at<float>(w, c), 2);
      if (s < best) best = s, truth[r] = w;
    }
  }
  const auto ids = vocab.quantize(q, false);
  for (int r = 0; r < q.rows; ++r) EXPECT_EQ(ids[r], truth[r]) << "query " << r;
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
  EXPECT_TRUE(path == "avx2" || path == "sse2" || path == "scalar");
}

// Every kernel this CPU runs against the double-precision definition, for widths that exercise
// the 8-float vector body, the scalar tail and row counts that are not multiples of 4.
TEST(Vocabulary, SquaredL2KernelsMatchTheDefinition) {
  std::mt19937 rng(4);
  std::normal_distribution<float> g(0, 1);
  std::vector<std::string> paths = {"scalar"};
  const std::string best = IncrementalVocabulary::simd_path();
  if (best != "scalar") paths.push_back("sse2");
  if (best == "avx2") paths.push_back("avx2");
  for (int cols : {1, 7, 8, 33, 64, 128}) {
    const size_t rows = 11;
    std::vector<float> q(cols), w(rows * cols), out(rows);
    for (auto& v : q) v = g(rng);
    for (auto& v : w) v = g(rng);
    for (const auto& path : paths) {
      squared_l2_to_rows(q.data(), w.data(), rows, cols, out.data(), path.c_str());
      for (size_t r = 0; r < rows; ++r) {
        double ref = 0;
        for (int c = 0; c < cols; ++c) ref += std::pow(double(q[c]) - w[r * cols + c], 2);
        EXPECT_NEAR(out[r], ref, 1e-4 * (1 + ref)) << path << " cols " << cols << " row " << r;
      }
    }
  }
  EXPECT_THROW(squared_l2_to_rows(nullptr, nullptr, 0, 0, nullptr, "avx9"), std::invalid_argument);
  VocabularyOptions o;
  o.kernel = "neon-on-x86";
  EXPECT_THROW(IncrementalVocabulary{o}, std::invalid_argument);
}

// A place seen again next to a look-alike (repeated texture): the ratio test fails, so the
// feature founds a new word, but nearest_existing still names the word of its first sighting,
// which is what loop verification pairs it by.
TEST(Vocabulary, NearestExistingWordSurvivesAFailedRatioTest) {
  std::mt19937 rng(4);
  std::normal_distribution<float> g(0, 1);
  cv::Mat first(2, 64, CV_32F);
  for (int c = 0; c < 64; ++c) first.at<float>(0, c) = g(rng);
  // Word 1: word 0 slightly changed, far enough apart to be two words, close enough to confuse.
  for (int c = 0; c < 64; ++c) first.at<float>(1, c) = first.at<float>(0, c) + 0.3f * g(rng);
  IncrementalVocabulary vocab;
  std::vector<int> nearest;
  const auto founded = vocab.quantize(first, true, &nearest);
  ASSERT_EQ(founded, (std::vector<int>{0, 1}));
  EXPECT_EQ(nearest, (std::vector<int>{-1, -1}));  // nothing existed before this call
  cv::Mat again(1, 64, CV_32F);
  // 45 % of the way to the look-alike: nearest is word 0, but d1/d2 = 0.45/0.55 > 0.8.
  for (int c = 0; c < 64; ++c)
    again.at<float>(0, c) = first.at<float>(0, c) + 0.45f * (first.at<float>(1, c) - first.at<float>(0, c));
  EXPECT_EQ(vocab.quantize(again, false, &nearest)[0], -1);  // localisation: no word, still paired
  EXPECT_EQ(nearest[0], 0);
  const auto ids = vocab.quantize(again, true, &nearest);
  EXPECT_EQ(ids[0], 2) << "expected a new word: the ratio test must fail between look-alikes";
  EXPECT_EQ(nearest[0], 0);
}
