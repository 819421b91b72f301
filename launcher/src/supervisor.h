// Starts one child process per launch-file process (the kestrel binary re-executed with
// `launch FILE --process NAME`), restarts them per policy, forwards SIGINT/SIGTERM and
// reports a non-zero exit when a child failed.
#pragma once

#include <string>

#include "launch_file.h"

namespace kestrel::launch {

struct SupervisorOptions {
  double shutdown_grace_s = 4.0;  ///< SIGTERM -> SIGKILL delay on shutdown
};

/// Returns the launcher's exit code: 0 when every child ended cleanly (or was stopped by the
/// operator), 1 when a child failed beyond its restart policy.
int supervise(const LaunchFile& file, const std::string& self_exe, const SupervisorOptions& options);

}  // namespace kestrel::launch
