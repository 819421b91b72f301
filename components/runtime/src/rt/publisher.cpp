#include "kestrel/rt/publisher.h"

#include <chrono>
#include <thread>

#include "kestrel/common/log.h"

namespace kestrel::rt {

namespace {
void on_offered_incompatible_qos(dds_entity_t writer, const dds_offered_incompatible_qos_status_t status,
                                 void* arg) {
  const auto* topic = &static_cast<const PublisherBase*>(arg)->topic();
  KLOG_ERROR("dds", "incompatible QoS on '" << *topic << "': a reader requested more than this writer offers "
                                            << "(policy id " << status.last_policy_id << ", "
                                            << status.total_count << " readers so far)");
}
}  // namespace

PublisherBase::PublisherBase(Context& context, std::string topic, const dds_topic_descriptor_t* type, const Qos& qos)
    : context_(context), topic_(std::move(topic)), qos_(qos) {
  const dds_entity_t t = context_.topic(topic_, type);
  dds_qos_t* q = make_dds_qos(qos_, false);
  dds_listener_t* listener = dds_create_listener(this);
  dds_lset_offered_incompatible_qos(listener, on_offered_incompatible_qos);
  dds_lset_publication_matched(listener, [](dds_entity_t, const dds_publication_matched_status_t st, void* arg) {
    static_cast<PublisherBase*>(arg)->remote_matched_.store(st.current_count);
  });
  writer_ = dds_create_writer(context_.participant(), t, q, listener);
  dds_delete_listener(listener);
  dds_delete_qos(q);
  if (writer_ < 0) throw std::runtime_error("cannot create writer on '" + topic_ + "': " + dds_strretcode(-writer_));
  context_.bus().add_publisher(topic_, type, qos_.transient_local ? qos_.depth : 0);
}

PublisherBase::~PublisherBase() {
  if (writer_ > 0) dds_delete(writer_);
}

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
  }
}

}  // namespace kestrel::rt
