// Priority queues for the grid searches, keyed by D* Lite's two-part key.
//
// Both queues address elements by a dense id in [0, capacity) (a planning-cell id) and support
// the operations D* Lite needs: insert, update (decrease or increase), remove, contains, top.
//   * IndexedBinaryHeap: binary heap with a position index per id -> true decrease/increase-key.
//   * LazyHeap: std::push_heap with stale entries; update/remove bump a per-id version and the
//     stale copies are skipped when they reach the top (fewer moves, more entries).
// `kestrel bench planner` measures both; IndexedBinaryHeap was faster here and is the default.
#pragma once

#include <algorithm>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

namespace kestrel::planning {

/// Lexicographic two-part key [k1; k2] (thesis Algorithm 2, calckey).
struct Key {
  double k1 = std::numeric_limits<double>::infinity();
  double k2 = std::numeric_limits<double>::infinity();
  bool operator<(const Key& o) const { return k1 < o.k1 || (k1 == o.k1 && k2 < o.k2); }
  bool operator>(const Key& o) const { return o < *this; }
  bool operator==(const Key& o) const { return k1 == o.k1 && k2 == o.k2; }
  static Key infinite() { return Key{}; }
};

class IndexedBinaryHeap {
 public:
  static constexpr const char* kName = "binary_heap_decrease_key";
  void resize(size_t capacity) { pos_.assign(capacity, -1); heap_.clear(); }
  size_t capacity() const { return pos_.size(); }
  bool empty() const { return heap_.empty(); }
  size_t size() const { return heap_.size(); }
  bool contains(uint32_t id) const { return pos_[id] >= 0; }
  Key top_key() const { return heap_.empty() ? Key::infinite() : heap_[0].key; }
  uint32_t top() const { return heap_[0].id; }
  Key key_of(uint32_t id) const { return heap_[size_t(pos_[id])].key; }

  void insert(uint32_t id, const Key& key) {
    pos_[id] = int32_t(heap_.size());
    heap_.push_back({key, id});
    sift_up(heap_.size() - 1);
  }
  void update(uint32_t id, const Key& key) {
    const size_t i = size_t(pos_[id]);
    const Key old = heap_[i].key;
    heap_[i].key = key;
    if (key < old) sift_up(i); else sift_down(i);
  }
  void remove(uint32_t id) {
    const size_t i = size_t(pos_[id]);
    pos_[id] = -1;
    const size_t last = heap_.size() - 1;
    if (i != last) {
      heap_[i] = heap_[last];
      pos_[heap_[i].id] = int32_t(i);
      heap_.pop_back();
      if (i > 0 && heap_[i].key < heap_[(i - 1) / 2].key) sift_up(i); else sift_down(i);
    } else {
      heap_.pop_back();
    }
  }
  void pop() { remove(heap_[0].id); }
  void clear() {
    for (const Entry& e : heap_) pos_[e.id] = -1;
    heap_.clear();
  }
  /// Re-addresses every element after the id space changed (grid growth).
  void remap(const std::function<uint32_t(uint32_t)>& new_id, size_t new_capacity) {
    pos_.assign(new_capacity, -1);
    for (size_t i = 0; i < heap_.size(); ++i) {
      heap_[i].id = new_id(heap_[i].id);
      pos_[heap_[i].id] = int32_t(i);
    }
  }
  /// For tests: verifies the heap property and the index.
  bool valid() const {
    for (size_t i = 0; i < heap_.size(); ++i) {
      if (pos_[heap_[i].id] != int32_t(i)) return false;
      if (i > 0 && heap_[i].key < heap_[(i - 1) / 2].key) return false;
    }
    return true;
  }

 private:
  struct Entry {
    Key key;
    uint32_t id;
  };
  void place(size_t i, const Entry& e) {
    heap_[i] = e;
    pos_[e.id] = int32_t(i);
  }
  void sift_up(size_t i) {
    const Entry e = heap_[i];
    while (i > 0) {
      const size_t p = (i - 1) / 2;
      if (!(e.key < heap_[p].key)) break;
      place(i, heap_[p]);
      i = p;
    }
    place(i, e);
  }
  void sift_down(size_t i) {
    const size_t n = heap_.size();
    if (i >= n) return;
    const Entry e = heap_[i];
    while (true) {
      size_t c = 2 * i + 1;
      if (c >= n) break;
      if (c + 1 < n && heap_[c + 1].key < heap_[c].key) ++c;
      if (!(heap_[c].key < e.key)) break;
      place(i, heap_[c]);
      i = c;
    }
    place(i, e);
  }
  std::vector<Entry> heap_;
  std::vector<int32_t> pos_;
};

class LazyHeap {
 public:
  static constexpr const char* kName = "lazy_deletion_heap";
  void resize(size_t capacity) { state_.assign(capacity, 0u); heap_.clear(); live_ = 0; }
  size_t capacity() const { return state_.size(); }
  bool empty() const { return live_ == 0; }
  size_t size() const { return live_; }
  bool contains(uint32_t id) const { return (state_[id] & kIn) != 0; }
  Key top_key() {
    drop_stale();
    return heap_.empty() ? Key::infinite() : heap_.front().key;
  }
  uint32_t top() {
    drop_stale();
    return heap_.front().id;
  }
  void insert(uint32_t id, const Key& key) {
    state_[id] = ((state_[id] + 1) & kVersion) | kIn;
    ++live_;
    push(id, key);
  }
  void update(uint32_t id, const Key& key) {
    state_[id] = ((state_[id] + 1) & kVersion) | kIn;
    push(id, key);
  }
  void remove(uint32_t id) {
    state_[id] = (state_[id] + 1) & kVersion;
    --live_;
  }
  void pop() { remove(top()); }
  void clear() {
    for (const Entry& e : heap_) state_[e.id] &= kVersion;
    heap_.clear();
    live_ = 0;
  }
  void remap(const std::function<uint32_t(uint32_t)>& new_id, size_t new_capacity) {
    std::vector<uint32_t> state(new_capacity, 0u);
    std::vector<Entry> kept;
    for (const Entry& e : heap_) {
      if (!fresh(e)) continue;
      const uint32_t n = new_id(e.id);
      state[n] = kIn;
      kept.push_back({e.key, n, 0u});
    }
    std::make_heap(kept.begin(), kept.end(), Greater());
    heap_.swap(kept);
    state_.swap(state);
  }
  /// Entries stored, stale ones included (memory cost of laziness).
  size_t stored() const { return heap_.size(); }

 private:
  static constexpr uint32_t kIn = 0x80000000u;
  static constexpr uint32_t kVersion = 0x7fffffffu;
  struct Entry {
    Key key;
    uint32_t id;
    uint32_t version;
  };
  struct Greater {
    bool operator()(const Entry& a, const Entry& b) const { return b.key < a.key; }
  };
  bool fresh(const Entry& e) const { return state_[e.id] == (e.version | kIn); }
  void push(uint32_t id, const Key& key) {
    heap_.push_back({key, id, state_[id] & kVersion});
    std::push_heap(heap_.begin(), heap_.end(), Greater());
  }
  void drop_stale() {
    while (!heap_.empty() && !fresh(heap_.front())) {
      std::pop_heap(heap_.begin(), heap_.end(), Greater());
      heap_.pop_back();
    }
  }
  std::vector<Entry> heap_;
  std::vector<uint32_t> state_;  // bit 31: in queue; bits 0..30: version
  size_t live_ = 0;
};

}  // namespace kestrel::planning
