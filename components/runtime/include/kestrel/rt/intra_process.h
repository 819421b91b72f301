// In-process delivery without serialisation: a publisher hands the same immutable sample
// (std::shared_ptr<const T>) to every subscriber of the topic in this process, like rclcpp's
// intra-process manager. DDS still carries the sample to other processes (readers are created
// with ignore-local = process, so DDS never delivers a second copy locally).
#pragma once

#include <dds/dds.h>

#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace kestrel::rt {

class LocalSink {
 public:
  virtual ~LocalSink() = default;
  virtual void deliver(const std::shared_ptr<const void>& sample) = 0;
};

class IntraProcessBus {
 public:
  /// Registers a local subscriber. Transient-local topics replay their latched samples.
  /// Throws std::runtime_error when the topic is used locally with another type.
  void add_sink(const std::string& topic, const dds_topic_descriptor_t* type, std::weak_ptr<LocalSink> sink,
                bool transient_local);
  /// Declares a publisher (type check + latch depth for transient-local topics).
  void add_publisher(const std::string& topic, const dds_topic_descriptor_t* type, int latch_depth);
  /// Delivers to every live local sink; returns how many received it.
  size_t publish(const std::string& topic, const std::shared_ptr<const void>& sample);
  size_t sink_count(const std::string& topic);

 private:
  struct Entry {
    const dds_topic_descriptor_t* type = nullptr;
    std::vector<std::weak_ptr<LocalSink>> sinks;
    int latch_depth = 0;
    std::deque<std::shared_ptr<const void>> latched;
  };
  Entry& entry(const std::string& topic, const dds_topic_descriptor_t* type);
  std::mutex mutex_;
  std::map<std::string, Entry> entries_;
};

}  // namespace kestrel::rt
