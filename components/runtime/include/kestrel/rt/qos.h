// Named QoS profiles (ROS 2 equivalents in docs/topics.md).
//   sensor : best-effort, volatile, keep-last 5  (images, clouds: newest wins)
//   state  : reliable, volatile, keep-last 10    (poses, paths, status, deltas)
//   map    : reliable, transient-local, keep-last 1 (snapshots: late joiners get the map)
//   events : reliable, volatile, keep-last 1000 (goals, loop events)
//   log    : reliable, transient-local, keep-last 1000 (event logs late joiners replay; tests
//            that must not lose the samples sent while discovery completes)
// Any profile can be `.batched()`: the DDS writer then packs consecutive samples into one
// datagram (Cyclone's write batching, which ddsperf enables for its throughput runs) and sends
// them when the datagram is full, when the publishing strand runs out of work, or on
// Publisher::flush(). That is ~3x the samples/s for small messages, at the price of latency
// up to the end of the current burst of work; leave it off for request/response topics.
#pragma once

#include <dds/dds.h>

#include <string>

namespace kestrel::rt {

struct Qos {
  bool reliable = true;
  bool transient_local = false;
  int depth = 10;  ///< keep-last depth; <= 0 means keep-all
  bool batch = false;  ///< write batching of the DDS writer (see above); readers ignore it
  /// DDS resource limit on samples a reader or writer holds (0 = unlimited). With keep-all it
  /// turns a slow reader into back-pressure on the writer instead of an ever-growing history.
  int max_samples = 0;

  static Qos sensor() { return {false, false, 5}; }
  static Qos state() { return {true, false, 10}; }
  static Qos map() { return {true, true, 1}; }
  static Qos events() { return {true, false, 1000}; }
  static Qos log() { return {true, true, 1000}; }
  /// Reliable keep-all: lossless streams where the writer should block rather than drop.
  static Qos keep_all() { return {true, false, 0}; }
  /// "sensor" | "state" | "map" | "events" | "log"; throws std::invalid_argument.
  static Qos by_name(const std::string& name);
  /// This profile with write batching on (only the writer side changes; it matches the same readers).
  Qos batched() const {
    Qos q = *this;
    q.batch = true;
    return q;
  }
  /// This profile with a resource limit of `n` samples (>= depth for keep-last).
  Qos limited(int n) const {
    Qos q = *this;
    q.max_samples = n;
    return q;
  }
  std::string describe() const;
};

/// Builds a Cyclone QoS (caller deletes with dds_delete_qos). XCDR1 is forced, as ROS 2 uses it.
dds_qos_t* make_dds_qos(const Qos& qos, bool for_reader);

}  // namespace kestrel::rt
