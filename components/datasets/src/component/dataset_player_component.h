// dataset_player: the DDS adapter of the dataset readers (shared by the component registration
// and `kestrel dataset play`, which composes one in-process and reads its summary at the end).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "kestrel/datasets/dataset.h"
#include "kestrel/datasets/playback_clock.h"
#include "kestrel/rt/component.h"

namespace kestrel::datasets {

/// What a player did, for the CLI's final report and the status string.
struct PlayerSummary {
  uint64_t published = 0;       ///< frames published on /stereo/frame (all passes)
  uint64_t ground_truth = 0;    ///< poses published on /dataset/ground_truth
  uint64_t skipped = 0;         ///< frames dropped by on_error: skip
  uint64_t problems = 0;        ///< per-frame problems reported by the reader
  uint64_t ack_timeouts = 0;    ///< lockstep: frames released after ack_timeout_s without an ack
  uint64_t late = 0;            ///< realtime/xN: frames released after their due time
  uint64_t passes = 0;          ///< completed passes over the dataset (loop: true)
  double seconds = 0;           ///< wall time from the first to the last publication
  bool finished = false;        ///< reached the end (or stopped on an error)
  bool error = false;           ///< on_error: stop hit a bad frame
  std::string error_message;
  std::string first_problem;
};

class DatasetPlayerComponent : public rt::Component {
 public:
  ~DatasetPlayerComponent() override;
  void configure(rt::Node& node) override;
  void activate() override;
  void deactivate() override;
  void shutdown() override;
  PlayerSummary summary() const;

 private:
  void run();
  /// Waits until the host activated everything and `wait_subscribers_` readers matched; false when stopped.
  bool wait_for_subscribers();
  bool release(int64_t seq, int64_t t_ns);
  void publish(const StereoSample& sample, int64_t seq, int64_t t_ns);
  void on_ack(int64_t stamp_ns);
  void update_status();
  void stop_thread();

  rt::Node* node_ = nullptr;
  std::string path_;
  DatasetOptions options_;
  std::unique_ptr<StereoSource> source_;
  PlaybackOptions playback_;
  std::unique_ptr<PlaybackClock> clock_;
  bool lockstep_ = false;
  bool loop_ = false;
  bool exit_at_end_ = false;
  bool publish_ground_truth_ = true;
  double gt_max_gap_s_ = 0.1;
  uint32_t wait_subscribers_ = 0;
  std::shared_ptr<rt::Publisher<kestrel_msg_dds__StereoFrame_>> frame_pub_;
  std::shared_ptr<rt::Publisher<nav_msgs_msg_dds__Odometry_>> gt_pub_;
  std::shared_ptr<void> ack_sub_;  // the typed Subscription for the chosen ack_type
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> all_active_{false};  // set by a (gated) timer: every composed component is active

  mutable std::mutex mutex_;  // guards summary_ and the ack bookkeeping below
  PlayerSummary summary_;
  int64_t last_stamp_ns_ = -1;
  int64_t last_seq_ = -1;
  int64_t first_publish_ns_ = 0;
};

}  // namespace kestrel::datasets
