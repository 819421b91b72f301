// Hosts a set of components in this process: creates them from their specs, runs the
// lifecycle, waits for SIGINT/SIGTERM or a shutdown request, then stops them in reverse order
// so every component flushes its outputs.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/common/parameters.h"
#include "kestrel/rt/component.h"
#include "kestrel/rt/context.h"

namespace kestrel::rt {

/// Period of every component's `kestrel/stats` (ComponentStats) message, in seconds. It is the
/// heartbeat: the supervisor reports a component whose stats stop (a stalled strand or a
/// SIGSTOPped process) within heartbeat_timeout_s, which must span a few periods so one late
/// message under load is not a false alarm.
inline constexpr double kStatsPeriodS = 0.25;

struct ComponentSpec {
  std::string type;
  std::string name;
  Parameters parameters;
  std::map<std::string, std::string> remaps;
  std::string where;  ///< "file:line" for error messages
};

class ComponentHost {
 public:
  ComponentHost(Context& context, Clock::Kind clock_kind = Clock::Kind::kWall);
  ~ComponentHost();

  /// Creates and configures one component; throws InputError (unknown type, bad or unknown
  /// parameter) naming the launch file location.
  void add(const ComponentSpec& spec);
  void activate_all();
  /// Blocks until SIGINT/SIGTERM (blocked in all threads by block_termination_signals()) or a
  /// Node::request_shutdown(); returns the requested exit code (130 on SIGINT).
  int spin();
  /// Deactivate + shutdown in reverse order, drain strands.
  void shutdown_all();
  Node* node(const std::string& name);
  Component* component(const std::string& name);

 private:
  struct Instance {
    std::unique_ptr<Node> node;
    std::unique_ptr<Component> component;
    // The stats heartbeat posts to the node's strand from the context's timer thread: cancelled
    // before the node is destroyed, or that thread posts into freed memory.
    Context::TimerId stats_timer = 0;
  };
  Context& context_;
  Clock clock_;
  std::vector<Instance> instances_;
  std::atomic<bool> all_active_{false};
  bool shut_down_ = false;
};

/// Blocks SIGINT/SIGTERM/SIGHUP in the calling thread (call first thing in main, before any
/// thread starts) so that ComponentHost::spin() can wait for them synchronously.
void block_termination_signals();
/// Thread-safe: makes spin() return `code`.
void request_process_shutdown(int code);

}  // namespace kestrel::rt
