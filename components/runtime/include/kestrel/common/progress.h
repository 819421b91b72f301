// Progress reporting for long CLI work: a single updating line on a terminal, silent
// when stderr is not a TTY (CI logs, pipes) or when quiet is requested (--json).
#pragma once

#include <chrono>
#include <string>

namespace kestrel {

class Progress {
 public:
  Progress(std::string label, size_t total, bool quiet = false);
  ~Progress();
  void update(size_t done);
  void finish();

 private:
  std::string label_;
  size_t total_;
  bool active_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace kestrel
