#include "supervisor.h"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <thread>
#include <vector>

#include "kestrel/common/log.h"

namespace kestrel::launch {

namespace {

struct Child {
  const ProcessSpec* spec = nullptr;
  pid_t pid = -1;
  int restarts = 0;
  double backoff_s = 0;
  std::chrono::steady_clock::time_point restart_at;
  bool finished = false;
  int exit_code = 0;
};

pid_t spawn(const std::string& self_exe, const std::string& launch_path, const std::string& process_name) {
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) {
    // A child must not outlive its supervisor (e.g. when the launcher is SIGKILLed).
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(1);  // the supervisor died before prctl took effect
    // The child keeps the blocked signal mask; ComponentHost::spin() waits for them.
    std::vector<std::string> args = {self_exe, "launch", launch_path, "--process", process_name};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(self_exe.c_str(), argv.data());
    std::fprintf(stderr, "kestrel: exec %s failed: %s\n", self_exe.c_str(), std::strerror(errno));
    _exit(127);
  }
  return pid;
}

std::string describe_status(int status) {
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return std::string("killed by signal ") + strsignal(WTERMSIG(status));
  return "stopped";
}

}  // namespace

int supervise(const LaunchFile& file, const std::string& self_exe, const SupervisorOptions& options) {
  std::vector<Child> children;
  for (const auto& p : file.processes) {
    Child c;
    c.spec = &p;
    c.backoff_s = p.restart_backoff_s;
    children.push_back(c);
  }
  for (auto& c : children) {
    c.pid = spawn(self_exe, file.path, c.spec->name);
    KLOG_INFO("launch", "started process '" << c.spec->name << "' pid " << c.pid);
  }
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  bool failed = false;
  bool stopping = false;
  auto stop_all = [&](int sig) {
    for (auto& c : children)
      if (c.pid > 0) kill(c.pid, sig);
  };
  std::chrono::steady_clock::time_point kill_deadline;
  for (;;) {
    // Reap children.
    int status = 0;
    pid_t pid;
    while ((pid = waitpid(-1, &status, WNOHANG)) > 0) {
      for (auto& c : children) {
        if (c.pid != pid) continue;
        c.pid = -1;
        const bool clean = WIFEXITED(status) && WEXITSTATUS(status) == 0;
        if (stopping) {
          c.finished = true;
          c.exit_code = clean ? 0 : 1;
          // Children killed by our own SIGTERM are a clean stop when they exit 0.
          if (!clean && !(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)) {
            KLOG_WARN("launch", "process '" << c.spec->name << "' " << describe_status(status) << " during shutdown");
          }
          break;
        }
        KLOG_INFO("launch", "process '" << c.spec->name << "' " << describe_status(status));
        if (!clean && c.spec->restart == RestartPolicy::kOnFailure && c.restarts < c.spec->max_restarts) {
          c.restart_at = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                                std::chrono::duration<double>(c.backoff_s));
          KLOG_WARN("launch", "restarting '" << c.spec->name << "' in " << c.backoff_s << " s (restart "
                                             << c.restarts + 1 << "/" << c.spec->max_restarts << ")");
          c.backoff_s = std::min(8.0, std::max(0.1, c.backoff_s * 2));
          ++c.restarts;
        } else {
          c.finished = true;
          c.exit_code = clean ? 0 : 1;
          if (!clean) {
            KLOG_ERROR("launch", "process '" << c.spec->name << "' failed: " << describe_status(status));
            failed = true;
          }
          if (c.spec->required || !clean) {
            if (!stopping) {
              KLOG_INFO("launch", (clean ? "required process finished" : "a process failed") << ", stopping all");
              stopping = true;
              stop_all(SIGTERM);
              kill_deadline = std::chrono::steady_clock::now() +
                              std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                  std::chrono::duration<double>(options.shutdown_grace_s));
            }
          }
        }
        break;
      }
    }
    const auto now = std::chrono::steady_clock::now();
    if (!stopping) {
      for (auto& c : children) {
        if (!c.finished && c.pid < 0 && now >= c.restart_at) {
          c.pid = spawn(self_exe, file.path, c.spec->name);
          KLOG_INFO("launch", "restarted process '" << c.spec->name << "' pid " << c.pid);
        }
      }
    }
    const bool all_done = std::all_of(children.begin(), children.end(), [](const Child& c) { return c.finished; });
    if (all_done) break;
    if (stopping) {
      const bool none_running = std::all_of(children.begin(), children.end(), [](const Child& c) { return c.pid < 0; });
      if (none_running) break;
      if (now > kill_deadline) {
        KLOG_WARN("launch", "children still running after " << options.shutdown_grace_s << " s, sending SIGKILL");
        stop_all(SIGKILL);
        kill_deadline = now + std::chrono::hours(1);
      }
    }
    timespec timeout{0, 50 * 1000 * 1000};
    siginfo_t info;
    const int sig = sigtimedwait(&set, &info, &timeout);
    if (sig > 0 && !stopping) {
      KLOG_INFO("launch", "received signal " << sig << ", stopping all processes");
      stopping = true;
      stop_all(SIGTERM);
      kill_deadline = std::chrono::steady_clock::now() +
                      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                          std::chrono::duration<double>(options.shutdown_grace_s));
    }
  }
  return failed ? 1 : 0;
}

}  // namespace kestrel::launch
