// Process helpers for integration tests: spawn `kestrel` (or any binary) with its output in a
// log file, signal it, and wait for exit with a timeout.
#pragma once

#include <sys/types.h>

#include <functional>
#include <string>
#include <vector>

namespace kestrel::test {

struct Child {
  pid_t pid = -1;
  std::string log_path;
};

/// Path of build/bin/kestrel (from $KESTREL_BIN).
std::string kestrel_bin();
/// Directory of helper binaries (build/bin).
std::string bin_dir();

Child spawn(const std::vector<std::string>& argv, const std::string& log_path);
/// SIGKILLs and reaps the child at scope exit unless it was already reaped, so a failed ASSERT
/// does not leave a component running into the next test of the same domain.
struct KillAtExit {
  Child& child;
  ~KillAtExit();
};
/// Exit code (128+signal when killed), or -1 on timeout.
int wait_exit(Child& child, double timeout_s);
/// Runs to completion, capturing stdout+stderr; returns the exit code.
int run(const std::vector<std::string>& argv, std::string* output, double timeout_s = 60);
std::string read_file(const std::string& path);
void write_file(const std::string& path, const std::string& text);
/// A fresh (emptied) directory under the gtest temp dir, unique per process and test: kestrel-<tag>-<pid>-<test>.
std::string test_dir(const std::string& tag);
/// Waits until `pred()` holds.
bool eventually(const std::function<bool()>& pred, double timeout_s);
/// PIDs whose command line contains every needle.
std::vector<pid_t> find_processes(const std::vector<std::string>& needles);
/// The shipped loopback Cyclone config ($KESTREL_SOURCE_DIR/config/cyclonedds/loopback.xml) as
/// inline XML with its MaxSampleSize removed: a rogue peer that sends samples of any size.
/// Throws std::runtime_error if the shipped config has no MaxSampleSize.
std::string cyclone_config_without_sample_limit();
/// VmHWM (peak resident set) of a process in MiB, from /proc; -1 if unreadable.
double peak_rss_mib(pid_t pid);

}  // namespace kestrel::test
