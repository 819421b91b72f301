// A serial task queue with its own worker thread. Each component instance gets one strand, so
// its callbacks never run concurrently with each other (no locking inside components), while
// different components run in parallel on the available cores.
//
// A strand created with a DDS participant waits on its own Cyclone waitset: DDS readers
// attached to it are taken and dispatched on the strand thread itself (one thread hop from the
// network to the callback, like an rclcpp executor), and posted tasks wake it through a guard
// condition. Without a participant it blocks on a condition variable. Nothing busy-waits.
// Before it blocks, a strand flushes the batched publishers its callbacks wrote to, so a burst
// of batched samples leaves in as few datagrams as possible and none is held back.
#pragma once

#include <dds/dds.h>

#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace kestrel::rt {

class Strand {
 public:
  explicit Strand(std::string name, dds_entity_t participant = 0);
  ~Strand();
  Strand(const Strand&) = delete;
  Strand& operator=(const Strand&) = delete;

  /// Thread-safe; tasks run in FIFO order. Ignored after stop().
  void post(std::function<void()> task);
  /// Blocks until every task posted so far has run (or the strand stopped).
  void drain();
  /// Runs what is queued, then joins the worker. Idempotent.
  void stop();
  /// Calls `on_data` on this strand whenever `reader` has data (needs a participant).
  void attach_reader(dds_entity_t reader, std::function<void()> on_data);
  void detach_reader(dds_entity_t reader);
  bool has_waitset() const { return waitset_ > 0; }
  bool in_strand() const { return std::this_thread::get_id() == worker_.get_id(); }
  const std::string& name() const { return name_; }

 private:
  void run();
  void run_waitset();
  void wake();
  std::string name_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::deque<std::function<void()>> tasks_;
  bool stopping_ = false;
  bool busy_ = false;
  dds_entity_t waitset_ = 0;
  dds_entity_t guard_ = 0;
  std::mutex readers_mutex_;
  // cond -> (reader, fn); shared so dispatch copies a pointer, not the function object
  std::map<dds_entity_t, std::pair<dds_entity_t, std::shared_ptr<const std::function<void()>>>> readers_;
  std::thread worker_;
};

}  // namespace kestrel::rt
