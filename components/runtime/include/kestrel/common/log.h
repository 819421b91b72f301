// Levelled logging to stderr. Thread-safe (one line per call, never interleaved).
// Level from KESTREL_LOG_LEVEL (debug|info|warn|error) or set_level().
#pragma once

#include <sstream>
#include <string>

namespace kestrel::log {

enum class Level { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3, kOff = 4 };

void set_level(Level level);
Level level();
bool enabled(Level level);
/// Parses "debug", "info", "warn", "error", "off"; throws std::invalid_argument otherwise.
Level parse_level(const std::string& text);
/// Writes "[time] LEVEL tag: message".
void write(Level level, const std::string& tag, const std::string& message);

}  // namespace kestrel::log

#define KESTREL_LOG(level, tag, expr)                                        \
  do {                                                                      \
    if (::kestrel::log::enabled(level)) {                                   \
      std::ostringstream kestrel_log_stream_;                               \
      kestrel_log_stream_ << expr;                                          \
      ::kestrel::log::write(level, tag, kestrel_log_stream_.str());         \
    }                                                                       \
  } while (0)
#define KLOG_DEBUG(tag, expr) KESTREL_LOG(::kestrel::log::Level::kDebug, tag, expr)
#define KLOG_INFO(tag, expr) KESTREL_LOG(::kestrel::log::Level::kInfo, tag, expr)
#define KLOG_WARN(tag, expr) KESTREL_LOG(::kestrel::log::Level::kWarn, tag, expr)
#define KLOG_ERROR(tag, expr) KESTREL_LOG(::kestrel::log::Level::kError, tag, expr)
