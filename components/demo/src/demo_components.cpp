// demo_source publishes numbered Ping messages at a rate; demo_relay republishes each with a
// transformed payload; demo_sink records what it received and writes it to a file on shutdown.
// They exercise the whole runtime (parameters, timers, QoS, intra-process and DDS delivery,
// lifecycle flush) and are what the composition tests compare across deployments.
#include <cstdio>
#include <fstream>
#include <vector>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/rt/component.h"

namespace kestrel::demo {
namespace {

using Ping = kestrel_msg_dds__Ping_;

class DemoSource : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    const double rate = node.params().get_double("rate_hz", 20.0, 0.1, 100000.0);
    count_ = static_cast<uint64_t>(node.params().get_int("count", 0, 0));  // 0 = forever
    payload_bytes_ = static_cast<size_t>(node.params().get_int("payload_bytes", 16, 0, 64 << 20));
    wait_subscribers_ = static_cast<uint32_t>(node.params().get_int("wait_for_subscribers", 0, 0, 100));
    publisher_ = node.create_publisher<Ping>(node.params().get_string("topic", "demo/numbers"),
                                             rt::Qos::by_name(node.params().get_choice(
                                                 "qos", "state", {"sensor", "state", "map", "events", "log"})));
    node.create_timer(1.0 / rate, [this] { tick(); });
  }

 private:
  void tick() {
    if (count_ && sent_ >= count_) return;
    if (wait_subscribers_ && publisher_->remote_subscribers() + publisher_->local_subscribers() < wait_subscribers_)
      return;  // hold the first message until the pipeline is connected
    auto msg = rt::make_message<Ping>();
    msg->sequence_number = ++sent_;
    msg->send_time_ns = rt::Clock::monotonic_ns();
    rt::resize_sequence(msg->payload, payload_bytes_);
    for (size_t i = 0; i < payload_bytes_; ++i) msg->payload._buffer[i] = static_cast<uint8_t>((sent_ + i) & 0xff);
    publisher_->publish(msg);
    node_->set_status("sent " + std::to_string(sent_));
  }
  rt::Node* node_ = nullptr;
  std::shared_ptr<rt::Publisher<Ping>> publisher_;
  uint64_t count_ = 0, sent_ = 0;
  size_t payload_bytes_ = 16;
  uint32_t wait_subscribers_ = 0;
};

class DemoRelay : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    factor_ = node.params().get_int("multiply", 3, -1000, 1000);
    // Hold inputs until the output has a subscriber, so a test pipeline loses nothing while
    // discovery completes (volatile topics do not replay).
    hold_until_subscribed_ = node.params().get_bool("hold_until_subscribed", false);
    const rt::Qos qos = rt::Qos::by_name(
        node.params().get_choice("qos", "events", {"sensor", "state", "map", "events", "log"}));
    publisher_ = node.create_publisher<Ping>(node.params().get_string("output", "demo/relayed"), qos);
    subscription_ = node.create_subscription<Ping>(node.params().get_string("input", "demo/numbers"), qos,
                                                   [this](const rt::MessagePtr<Ping>& in) { relay(in); });
    if (hold_until_subscribed_) node.create_timer(0.05, [this] { flush(); });
  }

 private:
  void relay(const rt::MessagePtr<Ping>& in) {
    rt::ScopedTimer t(node_->timing("relay"));
    auto out = rt::make_message<Ping>();
    out->sequence_number = in->sequence_number * static_cast<uint64_t>(factor_);
    out->send_time_ns = in->send_time_ns;
    rt::assign_sequence(out->payload, in->payload._buffer, in->payload._length);
    held_.push_back(out);
    flush();
  }
  void flush() {
    if (hold_until_subscribed_ && publisher_->remote_subscribers() + publisher_->local_subscribers() == 0) return;
    for (const auto& m : held_) publisher_->publish(m);
    held_.clear();
  }
  rt::Node* node_ = nullptr;
  long factor_ = 3;
  bool hold_until_subscribed_ = false;
  std::vector<rt::MessagePtr<Ping>> held_;
  std::shared_ptr<rt::Publisher<Ping>> publisher_;
  std::shared_ptr<rt::Subscription<Ping>> subscription_;
};

class DemoSink : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    node_ = &node;
    output_ = node.params().get_string("output_file", "");
    expect_ = static_cast<uint64_t>(node.params().get_int("expect", 0, 0));
    subscription_ = node.create_subscription<Ping>(
        node.params().get_string("input", "demo/relayed"),
        rt::Qos::by_name(node.params().get_choice("qos", "events", {"sensor", "state", "map", "events", "log"})),
        [this](const rt::MessagePtr<Ping>& m) {
          received_.push_back(m->sequence_number);
          const double latency_ms = static_cast<double>(rt::Clock::monotonic_ns() - m->send_time_ns) * 1e-6;
          node_->timing("latency").record(latency_ms);
          if (expect_ && received_.size() == expect_) {
            KLOG_INFO(node_->name(), "received all " << expect_ << " messages");
            node_->request_shutdown(0);
          }
        });
  }
  void shutdown() override {
    if (output_.empty()) return;
    std::ofstream out(output_);
    for (uint64_t v : received_) out << v << '\n';
    KLOG_INFO(node_->name(), "wrote " << received_.size() << " received values to " << output_);
  }

 private:
  rt::Node* node_ = nullptr;
  std::string output_;
  uint64_t expect_ = 0;
  std::vector<uint64_t> received_;
  std::shared_ptr<rt::Subscription<Ping>> subscription_;
};

// Publishes PoseStamped on a configurable topic: a deliberately wrong-typed peer in tests.
class DemoPoseSource : public rt::Component {
 public:
  void configure(rt::Node& node) override {
    publisher_ = node.create_publisher<geometry_msgs_msg_dds__PoseStamped_>(
        node.params().get_string("topic", "demo/pose"), rt::Qos::state());
    node.create_timer(1.0 / node.params().get_double("rate_hz", 10.0, 0.1, 1000.0), [this] {
      auto m = rt::make_message<geometry_msgs_msg_dds__PoseStamped_>();
      rt::set_string(m->header.frame_id, "map");
      m->pose.orientation.w = 1.0;
      publisher_->publish(m);
    });
  }

 private:
  std::shared_ptr<rt::Publisher<geometry_msgs_msg_dds__PoseStamped_>> publisher_;
};

}  // namespace
}  // namespace kestrel::demo

KESTREL_REGISTER_COMPONENT(kestrel::demo::DemoSource, "demo_source", "publishes numbered Ping messages at a rate");
KESTREL_REGISTER_COMPONENT(kestrel::demo::DemoRelay, "demo_relay", "multiplies Ping sequence numbers and republishes");
KESTREL_REGISTER_COMPONENT(kestrel::demo::DemoSink, "demo_sink", "records received Pings, writes them on shutdown");
KESTREL_REGISTER_COMPONENT(kestrel::demo::DemoPoseSource, "demo_pose_source", "publishes identity PoseStamped at a rate");
