#include <gtest/gtest.h>

#include <map>
#include <random>

#include "kestrel/dstar_planner/priority_queue.h"

using kestrel::planning::IndexedBinaryHeap;
using kestrel::planning::Key;
using kestrel::planning::LazyHeap;

template <class Q>
class HeapTest : public ::testing::Test {};
using Heaps = ::testing::Types<IndexedBinaryHeap, LazyHeap>;
TYPED_TEST_SUITE(HeapTest, Heaps);

// Random insert/update/remove/pop against a std::map reference (ties broken by id is not
// required, so only the top key is compared and the popped id must carry that key).
TYPED_TEST(HeapTest, MatchesReferenceUnderRandomOperations) {
  std::mt19937 rng(7);
  const uint32_t n = 300;
  TypeParam q;
  q.resize(n);
  std::map<uint32_t, Key> ref;
  std::uniform_int_distribution<uint32_t> pick(0, n - 1);
  std::uniform_int_distribution<int> small(0, 20);  // many equal k1 values exercise k2 ties
  for (int step = 0; step < 40000; ++step) {
    const uint32_t id = pick(rng);
    const Key k{double(small(rng)), double(small(rng))};
    const int op = int(rng() % 4);
    if (op == 0 || op == 1) {
      if (ref.count(id)) { q.update(id, k); } else { q.insert(id, k); }
      ref[id] = k;
    } else if (op == 2) {
      if (ref.count(id)) { q.remove(id); ref.erase(id); }
    } else if (!ref.empty()) {
      const uint32_t top = q.top();
      ASSERT_TRUE(ref.count(top));
      q.pop();
      Key best = Key::infinite();
      for (const auto& [i, key] : ref) if (key < best) best = key;
      ASSERT_EQ(ref[top], best);
      ref.erase(top);
    }
    ASSERT_EQ(q.size(), ref.size());
    ASSERT_EQ(q.empty(), ref.empty());
    Key best = Key::infinite();
    for (const auto& [i, key] : ref) best = std::min(best, key, [](const Key& a, const Key& b) { return a < b; });
    ASSERT_EQ(q.top_key(), best);
    for (uint32_t probe = 0; probe < 3; ++probe) {
      const uint32_t p = pick(rng);
      ASSERT_EQ(q.contains(p), ref.count(p) == 1);
    }
  }
}

TYPED_TEST(HeapTest, ClearAndRemapKeepOrder) {
  TypeParam q;
  q.resize(10);
  for (uint32_t i = 0; i < 10; ++i) q.insert(i, {double(10 - i), 0});
  q.update(3, {0.5, 0});
  q.remove(9);
  // Remap into a bigger id space: id -> id * 3 + 1.
  q.remap([](uint32_t i) { return i * 3 + 1; }, 40);
  EXPECT_EQ(q.size(), 9u);
  EXPECT_TRUE(q.contains(3 * 3 + 1));
  EXPECT_FALSE(q.contains(9 * 3 + 1));
  EXPECT_FALSE(q.contains(3));
  std::vector<uint32_t> order;
  while (!q.empty()) { order.push_back(q.top()); q.pop(); }
  const std::vector<uint32_t> expected{10, 25, 22, 19, 16, 13, 7, 4, 1};
  EXPECT_EQ(order, expected);
  q.insert(5, {1, 1});
  q.clear();
  EXPECT_TRUE(q.empty());
  EXPECT_FALSE(q.contains(5));
  EXPECT_EQ(q.top_key(), Key::infinite());
}

TEST(IndexedBinaryHeap, InvariantHoldsAfterEveryOperation) {
  std::mt19937 rng(3);
  IndexedBinaryHeap q;
  q.resize(64);
  std::vector<bool> in(64, false);
  for (int step = 0; step < 5000; ++step) {
    const uint32_t id = rng() % 64;
    const Key k{double(rng() % 1000) / 7.0, double(rng() % 5)};
    if (!in[id]) { q.insert(id, k); in[id] = true; }
    else if (rng() % 2) { q.update(id, k); }
    else { q.remove(id); in[id] = false; }
    ASSERT_TRUE(q.valid());
  }
}
