// Starts one child process per launch-file process (the kestrel binary re-executed with
// `launch FILE --process NAME`), restarts them per policy, forwards SIGINT/SIGTERM and
// reports a non-zero exit when a child failed. It also watches every component's heartbeat
// (/kestrel/stats, published every rt::kStatsPeriodS (0.25 s) from the component's own strand): a component
// silent for heartbeat_timeout_s is reported as stalled (WARN log line naming component, process
// and pid, and the supervisor's own /kestrel/stats status), and again when it comes back.
#pragma once

#include <string>

#include "launch_file.h"

namespace kestrel::launch {

struct SupervisorOptions {
  double shutdown_grace_s = 4.0;  ///< SIGTERM -> SIGKILL delay on shutdown
  /// Wall seconds without a heartbeat before a component counts as stalled (0 = no watching).
  double heartbeat_timeout_s = 0.75;
};

/// Returns the launcher's exit code: 0 when every child ended cleanly (or was stopped by the
/// operator), 1 when a child failed beyond its restart policy.
int supervise(const LaunchFile& file, const std::string& self_exe, const SupervisorOptions& options);

}  // namespace kestrel::launch
