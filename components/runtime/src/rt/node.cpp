#include "kestrel/rt/node.h"

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <mutex>

#include "kestrel/common/log.h"

namespace kestrel::rt {

std::string dds_topic_name(const std::string& ros_name) {
  if (ros_name.rfind("rt/", 0) == 0) return ros_name;
  std::string n = ros_name;
  while (!n.empty() && n.front() == '/') n.erase(n.begin());
  return "rt/" + n;
}

namespace {
std::mutex& handler_mutex() {
  static std::mutex m;
  return m;
}
std::function<void(int)>& shutdown_handler() {
  static std::function<void(int)> h;
  return h;
}

struct ProcessUsage {
  double cpu_percent = 0;
  uint64_t rss_bytes = 0;
};

// CPU of the whole process since the previous call (percent of one core) and resident memory.
ProcessUsage sample_process_usage() {
  static std::mutex m;
  static double last_cpu_s = -1, last_wall_s = 0;
  ProcessUsage u;
  std::ifstream statm("/proc/self/statm");
  uint64_t size = 0, resident = 0;
  if (statm >> size >> resident) u.rss_bytes = resident * static_cast<uint64_t>(sysconf(_SC_PAGESIZE));
  std::ifstream stat("/proc/self/stat");
  std::string line;
  std::getline(stat, line);
  const auto close = line.rfind(')');
  if (close != std::string::npos) {
    unsigned long utime = 0, stime = 0;
    // Fields after the command name: state(3) ... utime(14) stime(15).
    const char* p = line.c_str() + close + 2;
    char state;
    int skipped = std::sscanf(p, "%c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %lu %lu", &state, &utime, &stime);
    if (skipped == 3) {
      const double cpu_s = static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
      const double wall_s = static_cast<double>(Clock::monotonic_ns()) * 1e-9;
      std::lock_guard<std::mutex> lock(m);
      if (last_cpu_s >= 0 && wall_s > last_wall_s)
        u.cpu_percent = 100.0 * (cpu_s - last_cpu_s) / (wall_s - last_wall_s);
      last_cpu_s = cpu_s;
      last_wall_s = wall_s;
    }
  }
  return u;
}
}  // namespace

void Node::set_shutdown_handler(std::function<void(int)> handler) {
  std::lock_guard<std::mutex> lock(handler_mutex());
  shutdown_handler() = std::move(handler);
}

Node::Node(Context& context, std::string name, std::string type, Parameters parameters,
           std::map<std::string, std::string> remaps, Clock* clock)
    : context_(context),
      name_(std::move(name)),
      type_(std::move(type)),
      params_(std::move(parameters)),
      remaps_(std::move(remaps)),
      clock_(clock),
      strand_(name_, context.participant()) {
  stats_publisher_ = std::make_shared<Publisher<kestrel_msg_dds__ComponentStats_>>(
      context_, dds_topic_name("kestrel/stats"), Qos::state());
}

Node::~Node() {
  for (auto id : timers_) context_.cancel_timer(id);
  strand_.stop();
  for (auto* s : subscriptions_) s->stop();
}

std::string Node::resolve(const std::string& ros_name) const {
  auto it = remaps_.find(ros_name);
  const std::string& n = it != remaps_.end() ? it->second : ros_name;
  return dds_topic_name(n);
}

void Node::create_timer(double period_s, std::function<void()> callback) {
  timers_.push_back(context_.add_timer(period_s, &strand_, [this, cb = std::move(callback)] {
    if (state_ == State::kActive && (!timer_gate_ || timer_gate_->load())) cb();
  }));
}

TimingStat& Node::timing(const std::string& stage) {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  auto& slot = timings_[stage];
  if (!slot) slot = std::make_unique<TimingStat>(stage);
  return *slot;
}

void Node::set_status(const std::string& status) {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  status_ = status;
}

std::string Node::status() const {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  return status_;
}

void Node::request_shutdown(int exit_code) {
  std::function<void(int)> h;
  {
    std::lock_guard<std::mutex> lock(handler_mutex());
    h = shutdown_handler();
  }
  if (h) h(exit_code);
}

void Node::set_state(State state) {
  state_ = state;
  for (auto* s : subscriptions_) s->set_enabled(state == State::kActive);
}

void Node::publish_stats() {
  auto msg = make_message<kestrel_msg_dds__ComponentStats_>();
  msg->header.stamp = to_time(Clock::wall_ns());
  set_string(msg->header.frame_id, "");
  set_string(msg->component, name_);
  set_string(msg->type, type_);
  set_string(msg->process, context_.process_name());
  msg->pid = static_cast<int32_t>(getpid());
  msg->state = static_cast<uint8_t>(state_.load());
  const ProcessUsage usage = sample_process_usage();
  msg->cpu_percent = usage.cpu_percent;
  msg->rss_bytes = usage.rss_bytes;
  std::vector<TimingSummary> summaries;
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    set_string(msg->status, status_);
    msg->heartbeat = ++heartbeat_;
    for (const auto& kv : timings_) summaries.push_back(kv.second->summary());
  }
  resize_sequence(msg->timings, summaries.size());
  for (size_t i = 0; i < summaries.size(); ++i) {
    auto& t = msg->timings._buffer[i];
    set_string(t.name, summaries[i].name);
    t.count = summaries[i].count;
    t.last_ms = summaries[i].last_ms;
    t.median_ms = summaries[i].median_ms;
    t.p95_ms = summaries[i].p95_ms;
    t.max_ms = summaries[i].max_ms;
  }
  stats_publisher_->publish(msg);
}

}  // namespace kestrel::rt
