#include "kestrel/common/log.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <stdexcept>

namespace kestrel::log {
namespace {
Level initial_level() {
  const char* env = std::getenv("KESTREL_LOG_LEVEL");
  if (!env) return Level::kInfo;
  try {
    return parse_level(env);
  } catch (...) {
    return Level::kInfo;
  }
}
std::atomic<int>& current() {
  static std::atomic<int> value(static_cast<int>(initial_level()));
  return value;
}
std::mutex& output_mutex() {
  static std::mutex m;
  return m;
}
const char* name(Level level) {
  switch (level) {
    case Level::kDebug: return "DEBUG";
    case Level::kInfo: return "INFO";
    case Level::kWarn: return "WARN";
    case Level::kError: return "ERROR";
    default: return "";
  }
}
}  // namespace

void set_level(Level level) { current().store(static_cast<int>(level)); }
Level level() { return static_cast<Level>(current().load()); }
bool enabled(Level l) { return static_cast<int>(l) >= current().load(); }

Level parse_level(const std::string& text) {
  if (text == "debug") return Level::kDebug;
  if (text == "info") return Level::kInfo;
  if (text == "warn" || text == "warning") return Level::kWarn;
  if (text == "error") return Level::kError;
  if (text == "off") return Level::kOff;
  throw std::invalid_argument("unknown log level '" + text + "' (debug|info|warn|error|off)");
}

void write(Level l, const std::string& tag, const std::string& message) {
  using namespace std::chrono;
  const double t = duration<double>(system_clock::now().time_since_epoch()).count();
  std::lock_guard<std::mutex> lock(output_mutex());
  std::fprintf(stderr, "[%.3f] %-5s %s: %s\n", t, name(l), tag.c_str(), message.c_str());
  std::fflush(stderr);
}

}  // namespace kestrel::log
