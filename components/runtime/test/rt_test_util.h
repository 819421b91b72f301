// Helpers shared by the runtime tests.
#pragma once

#include <chrono>
#include <thread>

namespace kestrel::rt::test {

/// Polls `pred` every millisecond; false if it is still false after `timeout_s` (a liveness
/// bound for asynchronous delivery, not a timing assertion).
template <class Pred>
bool wait_until(Pred pred, double timeout_s = 5.0) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!pred()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

}  // namespace kestrel::rt::test
