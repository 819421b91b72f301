#include "supervisor.h"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <random>
#include <thread>
#include <vector>

#include "kestrel/common/log.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/msgs.h"
#include "kestrel/rt/node.h"
#include "kestrel/rt/qos.h"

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

// argv of a child, built before fork(): the supervisor has DDS threads, so between fork and
// exec the child may only make async-signal-safe calls (no allocation).
struct ChildArgs {
  std::vector<std::string> strings;
  std::vector<char*> argv;
  ChildArgs(const std::string& self_exe, const std::string& launch_path, const std::string& process_name)
      : strings{self_exe, "launch", launch_path, "--process", process_name} {
    for (auto& a : strings) argv.push_back(a.data());
    argv.push_back(nullptr);
  }
};

pid_t spawn(const ChildArgs& args) {
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) {
    // A child must not outlive its supervisor (e.g. when the launcher is SIGKILLed).
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(1);  // the supervisor died before prctl took effect
    // The child keeps the blocked signal mask; ComponentHost::spin() waits for them.
    execv(args.argv[0], args.argv.data());
    static const char msg[] = "kestrel: exec of the launcher binary failed\n";
    (void)!write(2, msg, sizeof(msg) - 1);
    _exit(127);
  }
  return pid;
}

double wall_now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Watches /kestrel/stats of every component and reports the ones that fall silent. Runs on the
// supervisor's loop (poll(), no callbacks), so it needs no locking.
class HeartbeatMonitor {
 public:
  HeartbeatMonitor(const LaunchFile& file, double timeout_s) : timeout_s_(timeout_s) {
    rt::ContextOptions o;
    o.domain_id = file.domain_id;
    o.dds_config = file.dds_config;
    o.process_name = "supervisor";
    context_ = std::make_unique<rt::Context>(o);
    const dds_entity_t topic = context_->topic(rt::dds_topic_name("/kestrel/stats"), &kestrel_msg_dds__ComponentStats__desc);
    dds_qos_t* rq = rt::make_dds_qos(rt::Qos::keep_all(), true);
    reader_ = rt::check_dds(dds_create_reader(context_->participant(), topic, rq, nullptr), "heartbeat reader");
    dds_delete_qos(rq);
    dds_qos_t* wq = rt::make_dds_qos(rt::Qos::state(), false);
    writer_ = rt::check_dds(dds_create_writer(context_->participant(), topic, wq, nullptr), "supervisor status writer");
    dds_delete_qos(wq);
  }
  ~HeartbeatMonitor() {
    dds_delete(reader_);
    dds_delete(writer_);
  }

  /// A child process ended: its components are not stalled, they are gone (reported on reaping).
  void process_ended(pid_t pid) {
    for (auto it = components_.begin(); it != components_.end();)
      it = it->second.pid == pid ? components_.erase(it) : std::next(it);
  }

  void poll() {
    const double now = wall_now_s();
    void* samples[16] = {};
    dds_sample_info_t infos[16];
    for (;;) {
      const int n = dds_take(reader_, samples, infos, 16, 16);
      if (n <= 0) break;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto* m = static_cast<const kestrel_msg_dds__ComponentStats_*>(samples[i]);
        const std::string name = rt::get_string(m->component);
        if (name == "supervisor") continue;
        Watched& w = components_[name];
        if (w.stalled)
          KLOG_INFO("launch", "heartbeat back: component '" << name << "' (process '" << w.process << "', pid "
                                                           << w.pid << ") after " << now - w.last_s << " s silent");
        w.stalled = false;
        w.process = rt::get_string(m->process);
        w.pid = m->pid;
        w.last_s = now;
      }
      dds_return_loan(reader_, samples, n);
      if (n < 16) break;
    }
    bool changed = false;
    for (auto& [name, w] : components_) {
      if (w.stalled || now - w.last_s <= timeout_s_) continue;
      w.stalled = true;
      changed = true;
      KLOG_WARN("launch", "heartbeat lost: component '" << name << "' (process '" << w.process << "', pid " << w.pid
                                                       << ") stalled, no /kestrel/stats for " << now - w.last_s << " s");
    }
    if (changed || now - last_status_s_ >= 1.0) publish_status(now);
  }

 private:
  struct Watched {
    std::string process;
    int32_t pid = 0;
    double last_s = 0;
    bool stalled = false;
  };

  void publish_status(double now) {
    last_status_s_ = now;
    std::string stalled;
    for (const auto& [name, w] : components_)
      if (w.stalled) stalled += (stalled.empty() ? "" : ", ") + name + " (" + w.process + ")";
    const std::string status = stalled.empty() ? std::to_string(components_.size()) + " components alive"
                                               : "stalled: " + stalled;
    kestrel_msg_dds__ComponentStats_ m{};
    rt::fill_header(m.header, rt::Clock::monotonic_ns(), "");
    rt::set_string(m.component, "supervisor");
    rt::set_string(m.type, "supervisor");
    rt::set_string(m.process, "supervisor");
    rt::set_string(m.status, status);
    m.pid = getpid();
    m.state = 2;
    m.heartbeat = ++heartbeat_;
    dds_write(writer_, &m);
    kestrel_msg_dds__ComponentStats__free(&m, DDS_FREE_CONTENTS);
  }

  double timeout_s_;
  std::unique_ptr<rt::Context> context_;
  dds_entity_t reader_ = 0, writer_ = 0;
  std::map<std::string, Watched> components_;
  double last_status_s_ = 0;
  uint64_t heartbeat_ = 0;
};

std::string describe_status(int status) {
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return std::string("killed by signal ") + strsignal(WTERMSIG(status));
  return "stopped";
}

}  // namespace

int supervise(const LaunchFile& file, const std::string& self_exe, const SupervisorOptions& options) {
  // One id per `kestrel launch`, inherited by every child and by its restarts: state a component
  // saved for its own restart (the VO's state_path) is only resumed within the same run.
  std::random_device entropy;
  char run_id[32];
  std::snprintf(run_id, sizeof run_id, "%08x%08x", entropy(), entropy());
  setenv("KESTREL_RUN_ID", run_id, 1);
  std::vector<Child> children;
  std::vector<ChildArgs> child_args;
  for (const auto& p : file.processes) {
    Child c;
    c.spec = &p;
    c.backoff_s = p.restart_backoff_s;
    children.push_back(c);
    child_args.emplace_back(self_exe, file.path, p.name);
  }
  std::unique_ptr<HeartbeatMonitor> heartbeats;
  if (options.heartbeat_timeout_s > 0) heartbeats = std::make_unique<HeartbeatMonitor>(file, options.heartbeat_timeout_s);
  for (size_t i = 0; i < children.size(); ++i) {
    Child& c = children[i];
    c.pid = spawn(child_args[i]);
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
        if (heartbeats) heartbeats->process_ended(pid);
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
      for (size_t i = 0; i < children.size(); ++i) {
        Child& c = children[i];
        if (!c.finished && c.pid < 0 && now >= c.restart_at) {
          c.pid = spawn(child_args[i]);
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
    if (heartbeats && !stopping) heartbeats->poll();
    timespec timeout{0, 20 * 1000 * 1000};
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
