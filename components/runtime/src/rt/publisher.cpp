#include "kestrel/rt/publisher.h"

#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "kestrel/common/log.h"

#if defined(__SANITIZE_THREAD__)
#include <sanitizer/tsan_interface.h>
// Cyclone DDS is not instrumented: it hands the listener argument to its own threads through its
// own atomics, which TSan cannot see. These mark that hand-off (release before the writer exists,
// acquire first thing in each listener), so TSan orders the listener after construction; and the
// reverse at the end of life (release last thing in each listener, acquire once dds_delete has
// returned, which Cyclone guarantees only after every running listener call finished), so TSan
// orders the listener before the Publisher is freed.
#define KESTREL_TSAN_RELEASE(p) __tsan_release(p)
#define KESTREL_TSAN_ACQUIRE(p) __tsan_acquire(p)
#else
#define KESTREL_TSAN_RELEASE(p) ((void)(p))
#define KESTREL_TSAN_ACQUIRE(p) ((void)(p))
#endif

namespace kestrel::rt {

namespace {
void on_offered_incompatible_qos(dds_entity_t writer, const dds_offered_incompatible_qos_status_t status,
                                 void* arg) {
  KESTREL_TSAN_ACQUIRE(arg);
  const auto* topic = &static_cast<const PublisherBase*>(arg)->topic();
  KLOG_ERROR("dds", "incompatible QoS on '" << *topic << "': a reader requested more than this writer offers "
                                            << "(policy id " << status.last_policy_id << ", "
                                            << status.total_count << " readers so far)");
  KESTREL_TSAN_RELEASE(arg);
}
// Cyclone 0.10 has no per-writer batching QoS: a writer takes its batching mode from the
// domain's WriteBatch setting when it is created. Batching is therefore switched on only
// around the creation of a batched writer, and every Kestrel writer is created under this
// lock so none inherits the wrong mode. (Writers created with the raw C API on another thread
// at that very moment could; Kestrel's own code creates those on the main thread at startup.)
std::mutex& writer_creation_mutex() {
  static std::mutex m;
  return m;
}

// Batched publishers this thread wrote to and has not flushed. Flushed at thread exit too, so
// a worker thread that publishes and ends leaves nothing behind.
struct DirtyWriters {
  std::vector<std::weak_ptr<PublisherBase::BatchState>> writers;
  void flush_all() {
    std::vector<std::weak_ptr<PublisherBase::BatchState>> now;
    now.swap(writers);
    for (auto& w : now)
      if (auto s = w.lock()) s->flush();
  }
  ~DirtyWriters() { flush_all(); }
};
thread_local DirtyWriters t_dirty_writers;
}  // namespace

void flush_batched_writes() { t_dirty_writers.flush_all(); }
bool batched_writes_pending() { return !t_dirty_writers.writers.empty(); }

void PublisherBase::BatchState::flush() {
  // Clearing before flushing: a write racing with this either lands in this flush or sees
  // the flag clear and registers itself with its own thread.
  if (!dirty.exchange(false)) return;
  dds_write_flush(writer);
  flushes.fetch_add(1);
}

PublisherBase::PublisherBase(Context& context, std::string topic, const dds_topic_descriptor_t* type, const Qos& qos)
    : context_(context), topic_(std::move(topic)), qos_(qos) {
  const dds_entity_t t = context_.topic(topic_, type);
  dds_qos_t* q = make_dds_qos(qos_, false);
  dds_listener_t* listener = dds_create_listener(this);
  dds_lset_offered_incompatible_qos(listener, on_offered_incompatible_qos);
  dds_lset_publication_matched(listener, [](dds_entity_t, const dds_publication_matched_status_t st, void* arg) {
    KESTREL_TSAN_ACQUIRE(arg);
    static_cast<PublisherBase*>(arg)->remote_matched_.store(st.current_count);
    KESTREL_TSAN_RELEASE(arg);
  });
  KESTREL_TSAN_RELEASE(this);
  {
    std::lock_guard<std::mutex> lock(writer_creation_mutex());
    if (qos_.batch) dds_write_set_batch(true);
    writer_ = dds_create_writer(context_.participant(), t, q, listener);
    if (qos_.batch) dds_write_set_batch(false);
  }
  dds_delete_listener(listener);
  dds_delete_qos(q);
  if (writer_ < 0) throw std::runtime_error("cannot create writer on '" + topic_ + "': " + dds_strretcode(-writer_));
  context_.bus().add_publisher(topic_, type, qos_.transient_local ? qos_.depth : 0);
  if (qos_.batch) {
    batch_ = std::make_shared<BatchState>();
    batch_->writer = writer_;
  }
}

PublisherBase::~PublisherBase() {
  if (batch_) batch_->flush();
  if (writer_ > 0) dds_delete(writer_);
  KESTREL_TSAN_ACQUIRE(this);
}

void PublisherBase::flush() {
  if (batch_) batch_->flush();
}

uint64_t PublisherBase::flushes() const { return batch_ ? batch_->flushes.load() : 0; }

uint32_t PublisherBase::remote_subscribers() const { return remote_matched_.load(); }

uint32_t PublisherBase::local_subscribers() const {
  return static_cast<uint32_t>(context_.bus().sink_count(topic_));
}

bool PublisherBase::wait_for_remote_subscribers(uint32_t n, double timeout_s) const {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (remote_subscribers() < n) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

void PublisherBase::publish_erased(const std::shared_ptr<const void>& sample) {
  published_.fetch_add(1);
  context_.bus().publish(topic_, sample);
  // Serialise only for readers outside this process; transient-local writers always write so
  // DDS keeps the history for late joiners on other hosts.
  if (qos_.transient_local || remote_subscribers() > 0) {
    const dds_return_t rc = dds_write(writer_, sample.get());
    if (rc < 0) KLOG_WARN("dds", "write on '" << topic_ << "' failed: " << dds_strretcode(-rc));
    if (batch_ && !batch_->dirty.exchange(true)) t_dirty_writers.writers.push_back(batch_);
  }
}

}  // namespace kestrel::rt
