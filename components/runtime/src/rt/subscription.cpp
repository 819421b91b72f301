#include "kestrel/rt/subscription.h"

#include "kestrel/common/log.h"

namespace kestrel::rt {

namespace {
void on_requested_incompatible_qos(dds_entity_t reader, const dds_requested_incompatible_qos_status_t status,
                                   void* arg) {
  const auto* topic = &static_cast<const SubscriptionBase*>(arg)->topic();
  KLOG_ERROR("dds", "incompatible QoS on '" << *topic << "': a writer offers less than this reader requests "
                                            << "(policy id " << status.last_policy_id
                                            << "; e.g. a best-effort writer cannot feed a reliable reader)");
}
}  // namespace

SubscriptionBase::SubscriptionBase(Context& context, std::string topic, const dds_topic_descriptor_t* type,
                                   const Qos& qos, Strand* strand, Callback callback)
    : context_(context),
      topic_(std::move(topic)),
      type_(type),
      qos_(qos),
      strand_(strand),
      callback_(std::move(callback)) {}

SubscriptionBase::~SubscriptionBase() {
  stop();
  // Not in stop(): a take running on the strand holds a reference to this object, so only
  // here is it certain that none uses the spares.
  for (void* p : spare_samples_) dds_sample_free(p, type_, DDS_FREE_ALL);
}

void SubscriptionBase::start() {
  const dds_entity_t t = context_.topic(topic_, type_);
  dds_qos_t* q = make_dds_qos(qos_, true);
  dds_listener_t* listener = dds_create_listener(this);
  dds_lset_requested_incompatible_qos(listener, on_requested_incompatible_qos);
  reader_ = dds_create_reader(context_.participant(), t, q, listener);
  dds_delete_listener(listener);
  dds_delete_qos(q);
  if (reader_ < 0) throw std::runtime_error("cannot create reader on '" + topic_ + "': " + dds_strretcode(-reader_));
}

void SubscriptionBase::set_enabled(bool enabled) {
  std::unique_lock<std::mutex> lock(attach_mutex_);
  enabled_.store(enabled);
  if (enabled && !sink_added_ && !stopped_.load()) {
    // Joining the intra-process bus on first activation replays transient-local samples
    // to a subscriber that is ready for them.
    sink_added_ = true;
    std::weak_ptr<SubscriptionBase> weak = shared_from_this();
    context_.bus().add_sink(topic_, type_, weak, qos_.transient_local);
  }
  if (stopped_.load() || reader_ <= 0 || enabled == attached_) return;
  if (enabled) {
    std::weak_ptr<SubscriptionBase> weak = shared_from_this();
    auto on_data = [weak] {
      if (auto self = weak.lock()) self->take_from_dds();
    };
    if (strand_->has_waitset()) strand_->attach_reader(reader_, on_data);
    else context_.watch_reader(reader_, on_data);
  } else {
    if (strand_->has_waitset()) strand_->detach_reader(reader_);
    else context_.unwatch_reader(reader_);
  }
  attached_ = enabled;
}

void SubscriptionBase::stop() {
  std::lock_guard<std::mutex> lock(attach_mutex_);
  if (stopped_.exchange(true)) return;
  if (reader_ > 0) {
    if (attached_) {
      if (strand_->has_waitset()) strand_->detach_reader(reader_);
      else context_.unwatch_reader(reader_);
      attached_ = false;
    }
    dds_delete(reader_);
    reader_ = 0;
  }
}

void SubscriptionBase::take_from_dds() {
  constexpr int kBatch = 16;
  const dds_topic_descriptor_t* type = type_;
  auto free_sample = [type](const void* p) { dds_sample_free(const_cast<void*>(p), type, DDS_FREE_ALL); };
  for (;;) {
    void* samples[kBatch];
    dds_sample_info_t infos[kBatch];
    for (auto& s : samples) {
      if (spare_samples_.empty()) {
        s = dds_alloc(type_->m_size);
      } else {
        s = spare_samples_.back();
        spare_samples_.pop_back();
      }
    }
    const int n = dds_take(reader_, samples, infos, kBatch, kBatch);
    const int taken = n > 0 ? n : 0;
    for (int i = 0; i < kBatch; ++i) {
      if (i >= taken) {
        spare_samples_.push_back(samples[i]);  // untouched by dds_take: still zeroed
        continue;
      }
      if (!infos[i].valid_data) {
        free_sample(samples[i]);
        continue;
      }
      std::shared_ptr<const void> owned(samples[i], free_sample);
      if (strand_->in_strand()) {
        // Already on the strand: dispatch directly (the reader's own history is the queue).
        if (enabled_.load() && !stopped_.load()) {
          received_.fetch_add(1);
          callback_(owned);
        }
      } else {
        deliver(owned);
      }
    }
    if (n < kBatch) break;
  }
}

void SubscriptionBase::deliver(const std::shared_ptr<const void>& sample) {
  if (stopped_.load() || !enabled_.load()) return;
  received_.fetch_add(1);
  bool schedule = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_.push_back(sample);
    while (qos_.depth > 0 && static_cast<int>(pending_.size()) > qos_.depth) {
      pending_.pop_front();
      dropped_.fetch_add(1);
    }
    if (!drain_scheduled_) {
      drain_scheduled_ = true;
      schedule = true;
    }
  }
  if (schedule) {
    std::weak_ptr<SubscriptionBase> weak = shared_from_this();
    strand_->post([weak] {
      if (auto self = weak.lock()) self->drain();
    });
  }
}

void SubscriptionBase::drain() {
  for (;;) {
    std::shared_ptr<const void> sample;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (pending_.empty()) {
        drain_scheduled_ = false;
        return;
      }
      sample = std::move(pending_.front());
      pending_.pop_front();
    }
    if (!stopped_.load()) callback_(sample);
  }
}

}  // namespace kestrel::rt
