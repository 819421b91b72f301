#include "kestrel/rt/subscription.h"

#include "kestrel/common/log.h"

namespace kestrel::rt {

namespace {
void on_requested_incompatible_qos(dds_entity_t reader, const dds_requested_incompatible_qos_status_t status,
                                   void* arg) {
  const auto* topic = static_cast<const std::string*>(arg);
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

SubscriptionBase::~SubscriptionBase() { stop(); }

void SubscriptionBase::start() {
  const dds_entity_t t = context_.topic(topic_, type_);
  dds_qos_t* q = make_dds_qos(qos_, true);
  dds_listener_t* listener = dds_create_listener(&topic_);
  dds_lset_requested_incompatible_qos(listener, on_requested_incompatible_qos);
  reader_ = dds_create_reader(context_.participant(), t, q, listener);
  dds_delete_listener(listener);
  dds_delete_qos(q);
  if (reader_ < 0) throw std::runtime_error("cannot create reader on '" + topic_ + "': " + dds_strretcode(-reader_));
  std::weak_ptr<SubscriptionBase> weak = shared_from_this();
  context_.watch_reader(reader_, [weak] {
    if (auto self = weak.lock()) self->take_from_dds();
  });
  context_.bus().add_sink(topic_, type_, weak, qos_.transient_local);
}

void SubscriptionBase::stop() {
  if (stopped_.exchange(true)) return;
  if (reader_ > 0) {
    context_.unwatch_reader(reader_);
    dds_delete(reader_);
    reader_ = 0;
  }
}

void SubscriptionBase::take_from_dds() {
  constexpr int kBatch = 8;
  for (;;) {
    void* samples[kBatch];
    dds_sample_info_t infos[kBatch];
    for (auto& s : samples) s = dds_alloc(type_->m_size);
    const int n = dds_take(reader_, samples, infos, kBatch, kBatch);
    const int taken = n > 0 ? n : 0;
    for (int i = 0; i < kBatch; ++i) {
      if (i < taken && infos[i].valid_data) {
        const dds_topic_descriptor_t* type = type_;
        std::shared_ptr<const void> owned(samples[i],
                                          [type](const void* p) { dds_sample_free(const_cast<void*>(p), type, DDS_FREE_ALL); });
        deliver(owned);
      } else {
        dds_sample_free(samples[i], type_, DDS_FREE_ALL);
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
    while (static_cast<int>(pending_.size()) > qos_.depth) {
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
