// The process-wide runtime: one DDS participant per process (shared by every composed
// component), the intra-process bus, the reader waitset thread and the timer thread.
//
// Threads: one waitset thread takes DDS samples for all readers and hands them to the owning
// component's strand; one timer thread posts timer callbacks to strands. Component code only
// ever runs on its strand.
#pragma once

#include <dds/dds.h>

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "kestrel/rt/intra_process.h"
#include "kestrel/rt/strand.h"

namespace kestrel::rt {

struct ContextOptions {
  /// DDS domain; -1 = $KESTREL_DOMAIN_ID, else Cyclone's default (0 or its config).
  int domain_id = -1;
  /// Cyclone XML (file path or inline XML). Empty = $CYCLONEDDS_URI / Cyclone defaults.
  std::string dds_config;
  std::string process_name = "kestrel";
};

/// Throws std::runtime_error("<what>: <dds_strretcode>") when rc < 0.
int32_t check_dds(int32_t rc, const std::string& what);

class Context {
 public:
  explicit Context(ContextOptions options = {});
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  dds_entity_t participant() const { return participant_; }
  int domain_id() const { return domain_id_; }
  const std::string& process_name() const { return options_.process_name; }
  IntraProcessBus& bus() { return bus_; }

  /// Topic entity for (name, type), created once. Throws if the process already uses the
  /// name with another type (a local type mismatch is a programming error).
  dds_entity_t topic(const std::string& name, const dds_topic_descriptor_t* descriptor);

  /// Calls `on_data` on the waitset thread whenever `reader` has data. `on_data` must take
  /// everything available and return quickly (post work to a strand).
  void watch_reader(dds_entity_t reader, std::function<void()> on_data);
  void unwatch_reader(dds_entity_t reader);

  using TimerId = uint64_t;
  /// Periodic timer; the first call happens one period from now. Callbacks go to `strand`.
  TimerId add_timer(double period_s, Strand* strand, std::function<void()> fn);
  void cancel_timer(TimerId id);

  /// Remote endpoints seen on the same topic name with another type (logged loudly as they
  /// are discovered); exposed for tests.
  std::vector<std::string> type_conflicts() const;

 private:
  void waitset_loop();
  void timer_loop();
  void check_remote_endpoint(dds_entity_t builtin_reader, bool is_publication);

  ContextOptions options_;
  int domain_id_ = 0;
  dds_entity_t domain_ = 0;
  dds_entity_t participant_ = 0;
  dds_entity_t waitset_ = 0;
  dds_entity_t wake_guard_ = 0;
  dds_entity_t builtin_pub_reader_ = 0;
  dds_entity_t builtin_sub_reader_ = 0;
  IntraProcessBus bus_;

  mutable std::mutex mutex_;
  std::map<std::string, std::pair<dds_entity_t, const dds_topic_descriptor_t*>> topics_;
  std::map<dds_entity_t, std::pair<dds_entity_t, std::function<void()>>> readers_;  // readcond -> (reader, fn)
  std::vector<std::string> type_conflicts_;
  std::map<std::string, std::set<std::pair<std::string, bool>>> remote_types_;  // topic -> (type, is_pub)
  void report_conflict_locked(const std::string& topic, const std::string& remote_type, bool is_publication,
                              const std::string& local_type);
  std::set<std::string> reported_conflicts_;
  std::atomic<bool> stopping_{false};
  std::thread waitset_thread_;

  struct Timer {
    double period_s;
    Strand* strand;
    std::function<void()> fn;
    std::chrono::steady_clock::time_point next;
    // A tick still waiting on its strand: further ticks are dropped, not queued, so a
    // callback slower than its period runs back to back at its own speed without a backlog.
    std::shared_ptr<std::atomic<bool>> pending = std::make_shared<std::atomic<bool>>(false);
  };
  std::mutex timer_mutex_;
  std::condition_variable timer_wake_;
  std::map<TimerId, Timer> timers_;
  TimerId next_timer_ = 1;
  std::thread timer_thread_;
};

}  // namespace kestrel::rt
