// Typed publisher: local subscribers get the shared sample through the intra-process bus;
// the DDS writer serialises it only when a reader in another process is matched.
//
// Batched publishers (Qos::batched()) leave samples in the writer's datagram until it is full
// or flushed. A thread that published on one is remembered (thread-local), and a Strand
// flushes them all before it blocks waiting for work, so component code never flushes by
// hand. Other threads call flush() (or flush_batched_writes()) when a burst ends.
#pragma once

#include <dds/dds.h>

#include <atomic>
#include <memory>
#include <stdexcept>
#include <string>

#include "kestrel/rt/context.h"
#include "kestrel/rt/message.h"
#include "kestrel/rt/qos.h"

namespace kestrel::rt {

class PublisherBase {
 public:
  PublisherBase(Context& context, std::string topic, const dds_topic_descriptor_t* type, const Qos& qos);
  virtual ~PublisherBase();
  PublisherBase(const PublisherBase&) = delete;
  PublisherBase& operator=(const PublisherBase&) = delete;

  const std::string& topic() const { return topic_; }
  /// Readers in other processes (or hosts) currently matched.
  uint32_t remote_subscribers() const;
  uint32_t local_subscribers() const;
  uint64_t published() const { return published_.load(); }
  /// Blocks until at least `n` remote readers matched or the timeout passes.
  bool wait_for_remote_subscribers(uint32_t n, double timeout_s) const;
  /// Sends what a batched writer still holds (no-op otherwise). Thread-safe.
  void flush();
  bool batched() const { return qos_.batch; }
  /// Flushes that actually sent held samples (a measure of how well batching coalesces).
  uint64_t flushes() const;

  /// State shared with the thread-local registry of writers that hold unsent samples; the
  /// registry keeps weak references so a publisher may die on any thread.
  struct BatchState {
    dds_entity_t writer = 0;
    std::atomic<bool> dirty{false};
    std::atomic<uint64_t> flushes{0};
    void flush();
  };

 protected:
  void publish_erased(const std::shared_ptr<const void>& sample);

 private:
  Context& context_;
  std::string topic_;
  Qos qos_;
  dds_entity_t writer_ = 0;
  std::atomic<uint64_t> published_{0};
  // Kept current by the publication-matched listener, so publish() does not query DDS.
  std::atomic<uint32_t> remote_matched_{0};
  std::shared_ptr<BatchState> batch_;  // null unless qos.batch
};

/// Flushes every batched publisher the calling thread wrote to since its last flush. Strands
/// call it before they wait; call it from other threads that publish batched bursts.
void flush_batched_writes();
/// True when the calling thread holds unflushed batched writes.
bool batched_writes_pending();

template <class T>
class Publisher : public PublisherBase {
 public:
  Publisher(Context& context, const std::string& topic, const Qos& qos)
      : PublisherBase(context, topic, TopicType<T>::descriptor(), qos) {}
  /// Thread-safe. The message must not be modified after publishing.
  void publish(const MessagePtr<T>& message) {
    if (!message) throw std::invalid_argument("publish: null message on " + topic());
    publish_erased(std::static_pointer_cast<const void>(message));
  }
};

}  // namespace kestrel::rt
