// A serial task queue with its own worker thread. Each component instance gets one strand, so
// its callbacks never run concurrently with each other (no locking inside components), while
// different components run in parallel on the available cores. Idle strands block on a
// condition variable: nothing busy-waits.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

namespace kestrel::rt {

class Strand {
 public:
  explicit Strand(std::string name);
  ~Strand();
  Strand(const Strand&) = delete;
  Strand& operator=(const Strand&) = delete;

  /// Thread-safe; tasks run in FIFO order. Ignored after stop().
  void post(std::function<void()> task);
  /// Blocks until every task posted so far has run (or the strand stopped).
  void drain();
  /// Runs what is queued, then joins the worker. Idempotent.
  void stop();
  bool in_strand() const { return std::this_thread::get_id() == worker_.get_id(); }
  const std::string& name() const { return name_; }

 private:
  void run();
  std::string name_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::deque<std::function<void()>> tasks_;
  bool stopping_ = false;
  bool busy_ = false;
  std::thread worker_;
};

}  // namespace kestrel::rt
