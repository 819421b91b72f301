#include "kestrel/rt/context.h"

#include <chrono>
#include <cstdlib>
#include <stdexcept>

#include "kestrel/common/log.h"

namespace kestrel::rt {

int32_t check_dds(int32_t rc, const std::string& what) {
  if (rc < 0) throw std::runtime_error(what + ": " + dds_strretcode(-rc));
  return rc;
}

namespace {
int resolve_domain(int requested) {
  if (requested >= 0) return requested;
  if (const char* env = std::getenv("KESTREL_DOMAIN_ID")) {
    char* end = nullptr;
    const long v = std::strtol(env, &end, 10);
    if (*env && *end == '\0' && v >= 0 && v <= 232) return static_cast<int>(v);
    throw std::runtime_error(std::string("KESTREL_DOMAIN_ID='") + env + "' is not a domain id in [0, 232]");
  }
  return -1;
}
}  // namespace

Context::Context(ContextOptions options) : options_(std::move(options)) {
  const int domain = resolve_domain(options_.domain_id);
  const dds_domainid_t did = domain >= 0 ? static_cast<dds_domainid_t>(domain) : DDS_DOMAIN_DEFAULT;
  if (!options_.dds_config.empty()) {
    if (domain < 0) throw std::runtime_error("a DDS config needs an explicit domain id");
    domain_ = dds_create_domain(did, options_.dds_config.c_str());
    if (domain_ < 0)
      throw std::runtime_error("cannot create DDS domain " + std::to_string(domain) + " from config '" +
                               options_.dds_config + "': " + dds_strretcode(-domain_));
  }
  participant_ = dds_create_participant(did, nullptr, nullptr);
  if (participant_ < 0)
    throw std::runtime_error(std::string("cannot create DDS participant (check CYCLONEDDS_URI / the Cyclone "
                                         "config and net.core.rmem_max): ") +
                             dds_strretcode(-participant_));
  dds_domainid_t actual = 0;
  dds_get_domainid(participant_, &actual);
  domain_id_ = static_cast<int>(actual);
  waitset_ = check_dds(dds_create_waitset(participant_), "create waitset");
  wake_guard_ = check_dds(dds_create_guardcondition(participant_), "create guard condition");
  check_dds(dds_waitset_attach(waitset_, wake_guard_, wake_guard_), "attach guard");
  builtin_pub_reader_ = dds_create_reader(participant_, DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
  builtin_sub_reader_ = dds_create_reader(participant_, DDS_BUILTIN_TOPIC_DCPSSUBSCRIPTION, nullptr, nullptr);
  for (dds_entity_t r : {builtin_pub_reader_, builtin_sub_reader_}) {
    if (r < 0) continue;
    const dds_entity_t cond = dds_create_readcondition(r, DDS_ANY_STATE);
    if (cond > 0) dds_waitset_attach(waitset_, cond, cond), readers_[cond] = {r, nullptr};
  }
  waitset_thread_ = std::thread([this] { waitset_loop(); });
  timer_thread_ = std::thread([this] { timer_loop(); });
}

Context::~Context() {
  stopping_.store(true);
  dds_set_guardcondition(wake_guard_, true);
  if (waitset_thread_.joinable()) waitset_thread_.join();
  {
    std::lock_guard<std::mutex> lock(timer_mutex_);
    timers_.clear();
  }
  timer_wake_.notify_all();
  if (timer_thread_.joinable()) timer_thread_.join();
  dds_delete(participant_);
  if (domain_ > 0) dds_delete(domain_);
}

dds_entity_t Context::topic(const std::string& name, const dds_topic_descriptor_t* descriptor) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = topics_.find(name);
  if (it != topics_.end()) {
    if (it->second.second != descriptor)
      throw std::runtime_error("topic '" + name + "' already used in this process with type '" +
                               it->second.second->m_typename + "', not '" + descriptor->m_typename + "'");
    return it->second.first;
  }
  const dds_entity_t t = dds_create_topic(participant_, descriptor, name.c_str(), nullptr, nullptr);
  if (t < 0)
    throw std::runtime_error("cannot create topic '" + name + "' of type '" + descriptor->m_typename +
                             "': " + dds_strretcode(-t));
  topics_[name] = {t, descriptor};
  auto remote = remote_types_.find(name);
  if (remote != remote_types_.end())
    for (const auto& rt : remote->second)
      if (rt.first != descriptor->m_typename) report_conflict_locked(name, rt.first, rt.second, descriptor->m_typename);
  return t;
}

void Context::watch_reader(dds_entity_t reader, std::function<void()> on_data) {
  const dds_entity_t cond = check_dds(dds_create_readcondition(reader, DDS_ANY_STATE), "create readcondition");
  {
    std::lock_guard<std::mutex> lock(mutex_);
    readers_[cond] = {reader, std::move(on_data)};
  }
  check_dds(dds_waitset_attach(waitset_, cond, cond), "attach readcondition");
}

void Context::unwatch_reader(dds_entity_t reader) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = readers_.begin(); it != readers_.end(); ++it) {
    if (it->second.first == reader) {
      dds_waitset_detach(waitset_, it->first);
      dds_delete(it->first);
      readers_.erase(it);
      return;
    }
  }
}

std::vector<std::string> Context::type_conflicts() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return type_conflicts_;
}

void Context::check_remote_endpoint(dds_entity_t builtin_reader, bool is_publication) {
  void* samples[16] = {nullptr};
  dds_sample_info_t infos[16];
  dds_guid_t own;
  dds_get_guid(participant_, &own);
  for (;;) {
    const int n = dds_take(builtin_reader, samples, infos, 16, 16);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(samples[i]);
      if (!ep->topic_name || !ep->type_name) continue;
      std::lock_guard<std::mutex> lock(mutex_);
      remote_types_[ep->topic_name].insert({ep->type_name, is_publication});
      auto it = topics_.find(ep->topic_name);
      if (it == topics_.end()) continue;
      const std::string expected = it->second.second->m_typename;
      if (expected != ep->type_name) report_conflict_locked(ep->topic_name, ep->type_name, is_publication, expected);
    }
    dds_return_loan(builtin_reader, samples, n);
  }
}

void Context::report_conflict_locked(const std::string& topic, const std::string& remote_type, bool is_publication,
                                     const std::string& local_type) {
  const std::string message = "type mismatch on topic '" + topic + "': a remote " +
                              (is_publication ? "publisher" : "subscriber") + " uses type '" + remote_type +
                              "', this process uses '" + local_type + "'; they will never communicate";
  if (reported_conflicts_.insert(message).second) {
    type_conflicts_.push_back(message);
    KLOG_ERROR("dds", message);
  }
}

void Context::waitset_loop() {
  std::vector<dds_attach_t> triggered(64);
  while (!stopping_.load()) {
    const dds_return_t n =
        dds_waitset_wait(waitset_, triggered.data(), triggered.size(), DDS_MSECS(500));
    if (stopping_.load()) break;
    if (n < 0) {
      KLOG_ERROR("dds", "waitset wait failed: " << dds_strretcode(-n));
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    for (dds_return_t i = 0; i < n && i < static_cast<dds_return_t>(triggered.size()); ++i) {
      const auto cond = static_cast<dds_entity_t>(triggered[i]);
      if (cond == wake_guard_) {
        dds_set_guardcondition(wake_guard_, false);
        continue;
      }
      std::function<void()> fn;
      dds_entity_t reader = 0;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        auto it = readers_.find(cond);
        if (it == readers_.end()) continue;
        reader = it->second.first;
        fn = it->second.second;
      }
      if (reader == builtin_pub_reader_ || reader == builtin_sub_reader_) {
        check_remote_endpoint(reader, reader == builtin_pub_reader_);
      } else if (fn) {
        fn();
      }
    }
  }
}

Context::TimerId Context::add_timer(double period_s, Strand* strand, std::function<void()> fn) {
  if (!(period_s > 0)) throw std::invalid_argument("timer period must be positive");
  std::lock_guard<std::mutex> lock(timer_mutex_);
  const TimerId id = next_timer_++;
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(period_s));
  timers_[id] = Timer{period_s, strand, std::move(fn), std::chrono::steady_clock::now() + period};
  timer_wake_.notify_all();
  return id;
}

void Context::cancel_timer(TimerId id) {
  std::lock_guard<std::mutex> lock(timer_mutex_);
  timers_.erase(id);
}

void Context::timer_loop() {
  std::unique_lock<std::mutex> lock(timer_mutex_);
  while (!stopping_.load()) {
    auto next = std::chrono::steady_clock::now() + std::chrono::seconds(1);
    for (const auto& kv : timers_) next = std::min(next, kv.second.next);
    timer_wake_.wait_until(lock, next);
    if (stopping_.load()) break;
    const auto now = std::chrono::steady_clock::now();
    for (auto& kv : timers_) {
      Timer& t = kv.second;
      if (t.next > now) continue;
      if (!t.pending->exchange(true)) {
        t.strand->post([pending = t.pending, fn = t.fn] {
          pending->store(false);
          fn();
        });
      }
      const auto period =
          std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(t.period_s));
      t.next += period;
      if (t.next < now) t.next = now + period;  // skip missed ticks instead of bursting
    }
  }
}

}  // namespace kestrel::rt
