// What a component sees of the runtime: its parameters, publishers, subscriptions, timers,
// clock, timing statistics and status. One Node per component instance; all callbacks created
// through it run on the instance's strand.
//
// Topic names are ROS names ("stereo/frame", "/goal_pose"); they resolve to DDS names with the
// rmw_cyclonedds convention: "rt/" + name without the leading slash, after the instance's remaps.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/common/parameters.h"
#include "kestrel/rt/clock.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/msgs.h"
#include "kestrel/rt/publisher.h"
#include "kestrel/rt/subscription.h"
#include "kestrel/rt/timing.h"

namespace kestrel::rt {

/// ROS name -> DDS topic name ("/a/b" or "a/b" -> "rt/a/b"; names already starting with
/// "rt/" are kept).
std::string dds_topic_name(const std::string& ros_name);

class Node {
 public:
  enum class State : uint8_t { kUnconfigured = 0, kInactive = 1, kActive = 2, kFinalized = 3, kError = 4 };

  Node(Context& context, std::string name, std::string type, Parameters parameters,
       std::map<std::string, std::string> remaps, Clock* clock);
  ~Node();

  const std::string& name() const { return name_; }
  const std::string& type() const { return type_; }
  const Parameters& params() const { return params_; }
  Context& context() { return context_; }
  Clock& clock() { return *clock_; }
  Strand& strand() { return strand_; }

  /// Applies remaps and returns the DDS topic name.
  std::string resolve(const std::string& ros_name) const;

  template <class T>
  std::shared_ptr<Publisher<T>> create_publisher(const std::string& topic, const Qos& qos) {
    auto p = std::make_shared<Publisher<T>>(context_, resolve(topic), qos);
    return p;
  }

  template <class T>
  std::shared_ptr<Subscription<T>> create_subscription(const std::string& topic, const Qos& qos,
                                                       std::function<void(const MessagePtr<T>&)> callback) {
    auto s = std::make_shared<Subscription<T>>(context_, resolve(topic), qos, &strand_, std::move(callback));
    subscriptions_.push_back(&s->base());
    s->base().set_enabled(state_ == State::kActive);
    keep_alive_.push_back(s);
    return s;
  }

  /// Periodic callback on this node's strand (first call after one period).
  void create_timer(double period_s, std::function<void()> callback);

  /// Named stage timing, published in ComponentStats.
  TimingStat& timing(const std::string& stage);
  void set_status(const std::string& status);
  std::string status() const;

  /// Asks the hosting process to shut down (e.g. a dataset player reached its end).
  void request_shutdown(int exit_code = 0);

  // Used by the hosting process.
  void set_state(State state);
  State state() const { return state_; }
  void publish_stats();
  static void set_shutdown_handler(std::function<void(int)> handler);
  /// Timers only fire once the hosting process has activated every component, so no source
  /// publishes before its downstream subscribers accept data.
  void set_timer_gate(const std::atomic<bool>* gate) { timer_gate_ = gate; }

 private:
  Context& context_;
  std::string name_;
  std::string type_;
  Parameters params_;
  std::map<std::string, std::string> remaps_;
  Clock* clock_;
  Strand strand_;
  std::atomic<State> state_{State::kUnconfigured};
  std::vector<SubscriptionBase*> subscriptions_;
  std::vector<std::shared_ptr<void>> keep_alive_;
  std::vector<Context::TimerId> timers_;
  const std::atomic<bool>* timer_gate_ = nullptr;
  mutable std::mutex stats_mutex_;
  std::map<std::string, std::unique_ptr<TimingStat>> timings_;
  std::string status_;
  uint64_t heartbeat_ = 0;
  std::shared_ptr<Publisher<kestrel_msg_dds__ComponentStats_>> stats_publisher_;
};

}  // namespace kestrel::rt
