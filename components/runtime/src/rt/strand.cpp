#include "kestrel/rt/strand.h"

#include <exception>
#include <stdexcept>
#include <vector>

#include "kestrel/common/log.h"
#include "kestrel/rt/publisher.h"

namespace kestrel::rt {

Strand::Strand(std::string name, dds_entity_t participant) : name_(std::move(name)) {
  if (participant > 0) {
    waitset_ = dds_create_waitset(participant);
    guard_ = dds_create_guardcondition(participant);
    if (waitset_ < 0 || guard_ < 0 || dds_waitset_attach(waitset_, guard_, guard_) < 0)
      throw std::runtime_error("strand " + name_ + ": cannot create its DDS waitset");
  }
  worker_ = std::thread([this] { waitset_ > 0 ? run_waitset() : run(); });
}

Strand::~Strand() {
  stop();
  if (waitset_ > 0) {
    std::lock_guard<std::mutex> lock(readers_mutex_);
    for (auto& kv : readers_) dds_delete(kv.first);
    readers_.clear();
    dds_delete(waitset_);
    dds_delete(guard_);
  }
}

void Strand::wake() {
  if (waitset_ > 0) dds_set_guardcondition(guard_, true);
  else wake_.notify_one();
}

void Strand::attach_reader(dds_entity_t reader, std::function<void()> on_data) {
  if (waitset_ <= 0) throw std::logic_error("strand " + name_ + " has no waitset");
  const dds_entity_t cond = dds_create_readcondition(reader, DDS_ANY_STATE);
  if (cond < 0) throw std::runtime_error("cannot create readcondition: " + std::string(dds_strretcode(-cond)));
  {
    std::lock_guard<std::mutex> lock(readers_mutex_);
    readers_[cond] = {reader, std::make_shared<const std::function<void()>>(std::move(on_data))};
  }
  dds_waitset_attach(waitset_, cond, cond);
}

void Strand::detach_reader(dds_entity_t reader) {
  std::lock_guard<std::mutex> lock(readers_mutex_);
  for (auto it = readers_.begin(); it != readers_.end(); ++it) {
    if (it->second.first != reader) continue;
    dds_waitset_detach(waitset_, it->first);
    dds_delete(it->first);
    readers_.erase(it);
    return;
  }
}

void Strand::run_waitset() {
  std::vector<dds_attach_t> triggered(64);
  for (;;) {
    dds_set_guardcondition(guard_, false);
    std::deque<std::function<void()>> batch;
    bool stopping;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      batch.swap(tasks_);
      stopping = stopping_;
      busy_ = !batch.empty();
    }
    for (auto& task : batch) {
      try {
        task();
      } catch (const std::exception& e) {
        KLOG_ERROR(name_, "callback threw: " << e.what());
      }
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      busy_ = false;
      if (tasks_.empty()) idle_.notify_all();
      if (stopping && tasks_.empty()) return;
      if (!tasks_.empty()) continue;
    }
    dds_return_t n = 0;
    if (batched_writes_pending()) {
      // Flush only when no more work is ready, so consecutive callbacks share datagrams.
      n = dds_waitset_wait(waitset_, triggered.data(), triggered.size(), 0);
      if (n == 0) flush_batched_writes();
    }
    if (n == 0) n = dds_waitset_wait(waitset_, triggered.data(), triggered.size(), DDS_SECS(1));
    for (dds_return_t i = 0; i < n; ++i) {
      const auto cond = static_cast<dds_entity_t>(triggered[i]);
      if (cond == guard_) continue;
      std::shared_ptr<const std::function<void()>> fn;
      {
        std::lock_guard<std::mutex> lock(readers_mutex_);
        auto it = readers_.find(cond);
        if (it != readers_.end()) fn = it->second.second;
      }
      if (!fn) continue;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        busy_ = true;
      }
      try {
        (*fn)();
      } catch (const std::exception& e) {
        KLOG_ERROR(name_, "callback threw: " << e.what());
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        busy_ = false;
      }
    }
  }
}

void Strand::post(std::function<void()> task) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    tasks_.push_back(std::move(task));
  }
  wake();
}

void Strand::drain() {
  if (in_strand()) return;  // would deadlock: the caller is the task
  std::unique_lock<std::mutex> lock(mutex_);
  idle_.wait(lock, [&] { return (tasks_.empty() && !busy_) || !worker_.joinable(); });
}

void Strand::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ && !worker_.joinable()) return;
    stopping_ = true;
  }
  wake();
  if (worker_.joinable() && !in_strand()) worker_.join();
  idle_.notify_all();
}

void Strand::run() {
  for (;;) {
    std::function<void()> task;
    if (batched_writes_pending()) {
      bool idle;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        idle = tasks_.empty();
      }
      if (idle) flush_batched_writes();
    }
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || !tasks_.empty(); });
      if (tasks_.empty()) {
        busy_ = false;
        idle_.notify_all();
        return;  // stopping and drained
      }
      task = std::move(tasks_.front());
      tasks_.pop_front();
      busy_ = true;
    }
    try {
      task();
    } catch (const std::exception& e) {
      KLOG_ERROR(name_, "callback threw: " << e.what());
    } catch (...) {
      KLOG_ERROR(name_, "callback threw a non-std exception");
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      busy_ = false;
      if (tasks_.empty()) idle_.notify_all();
    }
  }
}

}  // namespace kestrel::rt
