// Typed subscription. Samples from this process arrive through the intra-process bus (same
// object as published, no copy); samples from other processes through a DDS reader created
// with ignore-local = process. Either way the callback runs on the owning component's strand,
// in arrival order, with a keep-last queue of `qos.depth` (oldest dropped first and counted).
#pragma once

#include <dds/dds.h>

#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "kestrel/rt/context.h"
#include "kestrel/rt/message.h"
#include "kestrel/rt/qos.h"

namespace kestrel::rt {

class SubscriptionBase : public LocalSink, public std::enable_shared_from_this<SubscriptionBase> {
 public:
  using Callback = std::function<void(const std::shared_ptr<const void>&)>;
  SubscriptionBase(Context& context, std::string topic, const dds_topic_descriptor_t* type, const Qos& qos,
                   Strand* strand, Callback callback);
  ~SubscriptionBase() override;
  /// Must be called once after construction (needs shared_from_this).
  void start();
  void stop();

  void deliver(const std::shared_ptr<const void>& sample) override;
  const std::string& topic() const { return topic_; }
  uint64_t received() const { return received_.load(); }
  uint64_t dropped() const { return dropped_.load(); }
  /// While disabled (component inactive) DDS samples stay in the reader's history (so
  /// transient-local replays are not lost) and intra-process samples are discarded.
  void set_enabled(bool enabled);

 private:
  void take_from_dds();
  void drain();
  Context& context_;
  std::string topic_;
  const dds_topic_descriptor_t* type_;
  Qos qos_;
  Strand* strand_;
  Callback callback_;
  dds_entity_t reader_ = 0;
  std::mutex mutex_;
  std::deque<std::shared_ptr<const void>> pending_;
  bool drain_scheduled_ = false;
  std::atomic<bool> enabled_{false};
  bool attached_ = false;
  bool sink_added_ = false;
  std::mutex attach_mutex_;
  std::atomic<bool> stopped_{false};
  std::atomic<uint64_t> received_{0};
  std::atomic<uint64_t> dropped_{0};
  // Zeroed sample buffers dds_take did not fill, reused by the next take (only the taking
  // thread touches them) instead of allocating and freeing a full batch per wake-up.
  std::vector<void*> spare_samples_;
};

template <class T>
class Subscription {
 public:
  using Callback = std::function<void(const MessagePtr<T>&)>;
  Subscription(Context& context, const std::string& topic, const Qos& qos, Strand* strand, Callback callback)
      : impl_(std::make_shared<SubscriptionBase>(
            context, topic, TopicType<T>::descriptor(), qos, strand,
            [cb = std::move(callback)](const std::shared_ptr<const void>& s) {
              cb(std::static_pointer_cast<const T>(s));
            })) {
    impl_->start();
    impl_->set_enabled(true);  // a Node disables it again until its component is active
  }
  ~Subscription() { impl_->stop(); }
  SubscriptionBase& base() { return *impl_; }
  uint64_t received() const { return impl_->received(); }
  uint64_t dropped() const { return impl_->dropped(); }

 private:
  std::shared_ptr<SubscriptionBase> impl_;
};

}  // namespace kestrel::rt
