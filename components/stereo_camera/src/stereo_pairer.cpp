#include "kestrel/stereo_camera/stereo_pairer.h"

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <stdexcept>

namespace kestrel::stereo_camera {

StereoPairer::StereoPairer(const StereoPairerOptions& options)
    : options_(options),
      offset_ready_(!options.estimate_offset),
      settled_until_(std::numeric_limits<int64_t>::min()) {
  if (options_.tolerance_ns < 0) throw std::invalid_argument("StereoPairer: tolerance_ns must be >= 0");
  if (options_.reorder_window_ns < 0) throw std::invalid_argument("StereoPairer: reorder_window_ns must be >= 0");
  if (options_.max_buffered < 1) throw std::invalid_argument("StereoPairer: max_buffered must be >= 1");
  if (options_.estimate_offset && options_.offset_estimation_frames < 1)
    throw std::invalid_argument("StereoPairer: offset_estimation_frames must be >= 1");
  stats_.offset_ns = options_.right_offset_ns;
}

void StereoPairer::push_left(TimedFrame frame) { push(true, std::move(frame)); }
void StereoPairer::push_right(TimedFrame frame) { push(false, std::move(frame)); }

void StereoPairer::push(bool left, TimedFrame frame) {
  ++(left ? stats_.pushed_left : stats_.pushed_right);
  const int64_t key = frame.t_ns + (left ? 0 : stats_.offset_ns);
  if (key <= settled_until_) {
    ++stats_.dropped_late;
    ++(left ? stats_.dropped_left : stats_.dropped_right);
    return;
  }
  insert(left ? &left_ : &right_, Slot{key, std::move(frame)}, left);
  if (left) {
    max_left_ = seen_left_ ? std::max(max_left_, key) : key;
    seen_left_ = true;
  } else {
    max_right_ = seen_right_ ? std::max(max_right_, key) : key;
    seen_right_ = true;
  }
  if (!offset_ready_) maybe_estimate_offset();
  settle(false);
}

void StereoPairer::insert(std::deque<Slot>* buffer, Slot slot, bool left) {
  const auto pos = std::upper_bound(buffer->begin(), buffer->end(), slot.key,
                                    [](int64_t k, const Slot& s) { return k < s.key; });
  buffer->insert(pos, std::move(slot));
  const size_t capacity =
      offset_ready_ ? options_.max_buffered : std::max(options_.max_buffered, 4 * options_.offset_estimation_frames);
  while (buffer->size() > capacity) {
    settled_until_ = std::max(settled_until_, buffer->front().key);
    buffer->pop_front();
    ++stats_.dropped_overflow;
    ++(left ? stats_.dropped_left : stats_.dropped_right);
  }
}

void StereoPairer::maybe_estimate_offset() {
  const size_t n = options_.offset_estimation_frames;
  if (left_.size() < n || right_.size() < n) return;
  std::vector<int64_t> diffs;
  for (const Slot& r : right_) {
    auto it = std::lower_bound(left_.begin(), left_.end(), r.key, [](const Slot& s, int64_t k) { return s.key < k; });
    int64_t best = std::numeric_limits<int64_t>::max();
    if (it != left_.end()) best = it->key - r.key;
    if (it != left_.begin() && std::llabs(std::prev(it)->key - r.key) <= std::llabs(best)) best = std::prev(it)->key - r.key;
    diffs.push_back(best);
  }
  std::nth_element(diffs.begin(), diffs.begin() + diffs.size() / 2, diffs.end());
  const int64_t offset = diffs[diffs.size() / 2];
  for (Slot& r : right_) r.key += offset;
  max_right_ += offset;
  std::sort(right_.begin(), right_.end(), [](const Slot& a, const Slot& b) { return a.key < b.key; });
  stats_.offset_ns = options_.right_offset_ns + offset;
  stats_.offset_estimated = true;
  offset_ready_ = true;
}

void StereoPairer::settle(bool final_flush) {
  if (!offset_ready_) return;
  while (!left_.empty() || !right_.empty()) {
    const bool left_first = !left_.empty() && (right_.empty() || left_.front().key <= right_.front().key);
    const int64_t t = left_first ? left_.front().key : right_.front().key;
    if (!final_flush) {
      if (!seen_left_ || !seen_right_) return;
      const int64_t watermark = std::min(max_left_, max_right_) - options_.reorder_window_ns;
      if (t > watermark - 2 * options_.tolerance_ns) {
        // Not settled by time yet; a pair whose members no future frame can beat goes now,
        // so triggered cameras (identical stamps) are paired without waiting a frame.
        if (!try_pair(left_first, true)) return;
        settled_until_ = std::max(settled_until_, t);
        continue;
      }
    }
    try_pair(left_first, false);
    settled_until_ = std::max(settled_until_, t);
  }
}

bool StereoPairer::try_pair(bool left_first, bool early) {
  std::deque<Slot>& own = left_first ? left_ : right_;
  std::deque<Slot>& other = left_first ? right_ : left_;
  const int64_t t = own.front().key;
  const int64_t tol = options_.tolerance_ns;
  // Candidates of the earliest frame in the other stream, nearest first (ties: earlier).
  std::vector<size_t> candidates;
  auto it = std::lower_bound(other.begin(), other.end(), t - tol, [](const Slot& s, int64_t k) { return s.key < k; });
  for (; it != other.end() && it->key <= t + tol; ++it) candidates.push_back(static_cast<size_t>(it - other.begin()));
  std::stable_sort(candidates.begin(), candidates.end(), [&](size_t a, size_t b) {
    return std::llabs(other[a].key - t) < std::llabs(other[b].key - t);
  });
  if (early) {
    if (candidates.empty()) return false;
    candidates.resize(1);
    const int64_t d = std::llabs(other[candidates[0]].key - t);
    const int64_t own_max = (left_first ? max_left_ : max_right_) - options_.reorder_window_ns;
    const int64_t other_max = (left_first ? max_right_ : max_left_) - options_.reorder_window_ns;
    if (other_max < t + d || own_max < other[candidates[0]].key + d) return false;
  }
  for (size_t j : candidates) {
    const int64_t tj = other[j].key;
    // Nearest frame of our own stream to candidate j (ties go to the earlier one = ours).
    size_t nearest = 0;
    for (size_t k = 1; k < own.size() && own[k].key <= tj + tol; ++k)
      if (std::llabs(own[k].key - tj) < std::llabs(own[nearest].key - tj)) nearest = k;
    if (nearest != 0) continue;
    PairedFrames pair;
    Slot& l = left_first ? own.front() : other[j];
    Slot& r = left_first ? other[j] : own.front();
    pair.t_ns = l.frame.t_ns;
    pair.dt_ns = l.key - r.key;
    pair.left = std::move(l.frame);
    pair.right = std::move(r.frame);
    other.erase(other.begin() + static_cast<std::ptrdiff_t>(j));
    own.pop_front();
    ++stats_.paired;
    const int64_t abs_dt = std::llabs(pair.dt_ns);
    stats_.max_abs_dt_ns = std::max(stats_.max_abs_dt_ns, abs_dt);
    sum_abs_dt_ += static_cast<double>(abs_dt);
    stats_.mean_abs_dt_ns = sum_abs_dt_ / static_cast<double>(stats_.paired);
    ready_.push_back(std::move(pair));
    return true;
  }
  if (early) return false;
  own.pop_front();
  ++(left_first ? stats_.dropped_left : stats_.dropped_right);
  return false;
}

std::optional<PairedFrames> StereoPairer::pop() {
  if (ready_.empty()) return std::nullopt;
  PairedFrames out = std::move(ready_.front());
  ready_.pop_front();
  return out;
}

void StereoPairer::flush() {
  if (!offset_ready_) {
    if (!left_.empty() && !right_.empty()) {
      const size_t saved = options_.offset_estimation_frames;
      options_.offset_estimation_frames = std::min(left_.size(), right_.size());
      maybe_estimate_offset();
      options_.offset_estimation_frames = saved;
    } else {
      offset_ready_ = true;
    }
  }
  settle(true);
}

}  // namespace kestrel::stereo_camera
