#include "kestrel/rt/strand.h"

#include <exception>

#include "kestrel/common/log.h"

namespace kestrel::rt {

Strand::Strand(std::string name) : name_(std::move(name)), worker_([this] { run(); }) {}

Strand::~Strand() { stop(); }

void Strand::post(std::function<void()> task) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    tasks_.push_back(std::move(task));
  }
  wake_.notify_one();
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
  wake_.notify_one();
  if (worker_.joinable() && !in_strand()) worker_.join();
  idle_.notify_all();
}

void Strand::run() {
  for (;;) {
    std::function<void()> task;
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
