// Launch files: which processes to start, and which components (with parameters and topic
// remaps) each one composes. Format documented in docs/config.md.
#pragma once

#include <string>
#include <vector>

#include "kestrel/rt/process.h"

namespace kestrel::launch {

enum class RestartPolicy { kNever, kOnFailure };

struct ProcessSpec {
  std::string name;
  RestartPolicy restart = RestartPolicy::kNever;
  int max_restarts = 5;
  double restart_backoff_s = 0.5;  ///< doubles after each restart, capped at 8 s
  bool required = false;           ///< when it exits, everything shuts down
  std::vector<rt::ComponentSpec> components;
  std::string where;
};

struct LaunchFile {
  std::string path;
  int domain_id = -1;
  std::string dds_config;  ///< resolved path or inline XML
  std::string clock = "wall";
  double heartbeat_timeout_s = 0.75;  ///< supervisor: stall report after this long without stats (0 = off)
  std::vector<ProcessSpec> processes;
};

/// Parses and validates a launch file. Throws kestrel::InputError naming file:line and key for
/// bad YAML, unknown keys, wrong types, unknown component types and duplicate names.
LaunchFile load_launch_file(const std::string& path);

}  // namespace kestrel::launch
