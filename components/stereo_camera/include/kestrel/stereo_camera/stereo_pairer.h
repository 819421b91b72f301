// Pairs the frames of two free-running (or hardware-triggered) cameras by time stamp.
//
// Thesis section 3.4: two independent cameras do not produce identical time stamps unless
// they are hardware-synchronised (master/slave trigger); unsynchronised pairs give wrong
// depth. The pairer accepts identical stamps (triggered cameras) or the nearest stamps within
// `tolerance_ns`, and drops frames that have no partner, counting every drop.
//
// Rules (times in ns on the left camera's clock; right stamps are corrected by the clock
// offset first, t_right' = t_right + offset):
//   * a pair is (l, r) with |t_l - t_r'| <= tolerance and each is the other's nearest
//     candidate among the frames still unpaired; ties go to the earlier frame;
//   * a frame is settled (paired or dropped) once both streams have advanced past
//     t + 2 * tolerance + reorder_window, so frames may arrive out of order by up to
//     reorder_window_ns within their stream; a pair is released earlier when no frame still
//     to come could be nearer (identical stamps pair at once, no extra frame of latency);
//   * frames arriving after their time was settled are dropped as late;
//   * at most max_buffered frames per camera wait; beyond that the oldest is dropped
//     (a dead camera cannot grow memory without bound).
// Requirement for unambiguous pairing: jitter + tolerance < frame period / 2.
// Clock offset: a known constant offset goes in right_offset_ns; with estimate_offset the
// pairer holds the first offset_estimation_frames frames of each camera and takes the median
// of (t_left - t_right) over nearest neighbours (valid when |offset| < period / 2).
// Not thread-safe: one capture thread pushes and pops.
#pragma once

#include <cstdint>
#include <deque>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

namespace kestrel::stereo_camera {

struct TimedFrame {
  int64_t t_ns = 0;       ///< capture time stamp on this camera's clock, ns
  cv::Mat image;          ///< CV_8UC1 (may be empty in tests)
  int64_t sequence = 0;   ///< driver frame counter (V4L2 buffer sequence)
};

struct StereoPairerOptions {
  int64_t tolerance_ns = 5'000'000;     ///< max |t_left - t_right'| of a pair (default 5 ms)
  int64_t reorder_window_ns = 0;        ///< how late a frame may arrive within its own stream
  int64_t right_offset_ns = 0;          ///< known offset added to right stamps (left clock = right + offset)
  bool estimate_offset = false;         ///< estimate a constant offset from the first frames
  size_t offset_estimation_frames = 15; ///< frames per camera used for the estimate
  size_t max_buffered = 32;             ///< per camera
};

struct PairedFrames {
  int64_t t_ns = 0;   ///< left time stamp (the pair's time)
  int64_t dt_ns = 0;  ///< t_left - t_right' (after offset correction)
  TimedFrame left;
  TimedFrame right;
};

struct PairerStats {
  size_t pushed_left = 0, pushed_right = 0;
  size_t paired = 0;
  size_t dropped_left = 0, dropped_right = 0;  ///< all unpaired frames, including the two below
  size_t dropped_late = 0;                      ///< arrived after their time was settled
  size_t dropped_overflow = 0;                  ///< pushed out by max_buffered
  int64_t max_abs_dt_ns = 0;
  double mean_abs_dt_ns = 0;
  int64_t offset_ns = 0;        ///< offset in use
  bool offset_estimated = false;
};

class StereoPairer {
 public:
  explicit StereoPairer(const StereoPairerOptions& options = {});

  void push_left(TimedFrame frame);
  void push_right(TimedFrame frame);
  /// Next settled pair in time order, if any.
  std::optional<PairedFrames> pop();
  /// End of both streams: settles everything still buffered (pairs or drops).
  void flush();

  const PairerStats& stats() const { return stats_; }
  const StereoPairerOptions& options() const { return options_; }

 private:
  struct Slot {
    int64_t key;  // corrected time
    TimedFrame frame;
  };
  void push(bool left, TimedFrame frame);
  void insert(std::deque<Slot>* buffer, Slot slot, bool left);
  void maybe_estimate_offset();
  void settle(bool final_flush);
  /// Pairs or drops the earliest buffered frame. early = only pair, and only when no frame
  /// still to come could be a nearer partner; returns whether a pair was made.
  bool try_pair(bool left_is_earliest, bool early);

  StereoPairerOptions options_;
  PairerStats stats_;
  std::deque<Slot> left_, right_;
  std::deque<PairedFrames> ready_;
  bool offset_ready_;
  bool seen_left_ = false, seen_right_ = false;
  int64_t max_left_ = 0, max_right_ = 0;
  int64_t settled_until_;  // every time <= this has been decided
  double sum_abs_dt_ = 0;
};

}  // namespace kestrel::stereo_camera
