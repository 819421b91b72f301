#include "kestrel/rt/intra_process.h"

#include <stdexcept>

namespace kestrel::rt {

IntraProcessBus::Entry& IntraProcessBus::entry(const std::string& topic, const dds_topic_descriptor_t* type) {
  Entry& e = entries_[topic];
  if (!e.type) {
    e.type = type;
  } else if (e.type != type) {
    throw std::runtime_error("topic '" + topic + "' is used in this process with type '" + e.type->m_typename +
                             "' and '" + type->m_typename + "'");
  }
  return e;
}

void IntraProcessBus::add_sink(const std::string& topic, const dds_topic_descriptor_t* type,
                               std::weak_ptr<LocalSink> sink, bool transient_local) {
  std::vector<std::shared_ptr<const void>> replay;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Entry& e = entry(topic, type);
    e.sinks.push_back(sink);
    if (transient_local) replay.assign(e.latched.begin(), e.latched.end());
  }
  if (auto s = sink.lock())
    for (const auto& sample : replay) s->deliver(sample);
}

void IntraProcessBus::add_publisher(const std::string& topic, const dds_topic_descriptor_t* type, int latch_depth) {
  std::lock_guard<std::mutex> lock(mutex_);
  Entry& e = entry(topic, type);
  e.latch_depth = std::max(e.latch_depth, latch_depth);
}

size_t IntraProcessBus::publish(const std::string& topic, const std::shared_ptr<const void>& sample) {
  std::vector<std::shared_ptr<LocalSink>> targets;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = entries_.find(topic);
    if (it == entries_.end()) return 0;
    Entry& e = it->second;
    if (e.latch_depth > 0) {
      e.latched.push_back(sample);
      while (static_cast<int>(e.latched.size()) > e.latch_depth) e.latched.pop_front();
    }
    for (auto s = e.sinks.begin(); s != e.sinks.end();) {
      if (auto locked = s->lock()) {
        targets.push_back(std::move(locked));
        ++s;
      } else {
        s = e.sinks.erase(s);
      }
    }
  }
  for (const auto& t : targets) t->deliver(sample);
  return targets.size();
}

size_t IntraProcessBus::sink_count(const std::string& topic) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = entries_.find(topic);
  if (it == entries_.end()) return 0;
  size_t n = 0;
  for (const auto& s : it->second.sinks)
    if (!s.expired()) ++n;
  return n;
}

}  // namespace kestrel::rt
