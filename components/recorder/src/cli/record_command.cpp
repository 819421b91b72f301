// `kestrel record -o FILE [TOPIC ...] [--all]`: records DDS topics of any Kestrel type to MCAP
// (ros2 profile, cdr messages). Topics are learnt from the builtin DCPSPublication topic, so
// publishers that appear later are picked up; each reader copies its writer's reliability and
// durability. Everything runs on one thread blocked in a Cyclone waitset.
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>

#include "bag_common.h"
#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/recorder/mcap.h"
#include "kestrel/rt/cdr.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/msgs.h"
#include "kestrel/rt/process.h"

namespace kestrel::bag {
namespace {

struct RecordedTopic {
  std::string dds_name;
  std::string type;
  const dds_topic_descriptor_t* descriptor = nullptr;
  dds_entity_t reader = 0;
  dds_entity_t condition = 0;
  uint16_t channel = 0;
  bool header = false;
  uint64_t messages = 0;
  uint64_t bytes = 0;
};

class Recorder {
 public:
  Recorder(rt::Context& context, mcap::McapWriter& writer, std::set<std::string> wanted, bool all)
      : context_(context), writer_(writer), wanted_(std::move(wanted)), all_(all) {
    dds_get_guid(context_.participant(), &own_);
    waitset_ = rt::check_dds(dds_create_waitset(context_.participant()), "create waitset");
    publications_ = rt::check_dds(
        dds_create_reader(context_.participant(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr),
        "create DCPSPublication reader");
    publications_cond_ = dds_create_readcondition(publications_, DDS_ANY_STATE);
    dds_waitset_attach(waitset_, publications_cond_, publications_cond_);
  }
  ~Recorder() { dds_delete(waitset_); }

  /// Runs until SIGINT/SIGTERM or `duration_s` (> 0) elapses.
  void run(double duration_s) {
    const auto start = std::chrono::steady_clock::now();
    for (;;) {
      if (wait_for_termination_signal(0)) break;
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (duration_s > 0 && elapsed >= duration_s) break;
      // The timeout only bounds how late a signal / the duration is noticed.
      double wait_s = 0.1;
      if (duration_s > 0 && duration_s - elapsed < wait_s) wait_s = duration_s - elapsed;
      dds_attach_t triggered[16];
      const int n = dds_waitset_wait(waitset_, triggered, 16, static_cast<dds_duration_t>(wait_s * 1e9));
      for (int i = 0; i < n; ++i) {
        if (static_cast<dds_entity_t>(triggered[i]) == publications_cond_) {
          discover();
        } else {
          auto it = by_condition_.find(static_cast<dds_entity_t>(triggered[i]));
          if (it != by_condition_.end()) take(*it->second);
        }
      }
    }
    // Drain what already arrived.
    for (auto& [name, t] : topics_) take(t);
  }

  const std::map<std::string, RecordedTopic>& topics() const { return topics_; }

 private:
  void discover() {
    void* samples[32] = {nullptr};
    dds_sample_info_t infos[32];
    int n;
    while ((n = dds_take(publications_, samples, infos, 32, 32)) > 0) {
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(samples[i]);
        if (!ep->topic_name || !ep->type_name) continue;
        if (std::memcmp(&ep->participant_key, &own_, sizeof(own_)) == 0) continue;
        consider(ep->topic_name, ep->type_name, ep->qos);
      }
      dds_return_loan(publications_, samples, n);
    }
  }

  void consider(const std::string& name, const std::string& type, const dds_qos_t* qos) {
    if (topics_.count(name) || ignored_.count(name)) return;
    if (!all_ && !wanted_.count(name)) return;
    if (all_ && name.rfind("rt/", 0) != 0) return;  // only ROS-style topics with --all
    const dds_topic_descriptor_t* desc = rt::find_descriptor(type);
    if (!desc) {
      std::fprintf(stderr, "record: skipping %s: type '%s' is unknown to this Kestrel build\n", name.c_str(),
                   type.c_str());
      ignored_.insert(name);
      return;
    }
    const OfferedQos offered = offered_qos(qos);
    RecordedTopic& t = topics_[name];
    t.dds_name = name;
    t.type = type;
    t.descriptor = desc;
    t.header = starts_with_header(type);
    // Reliable writers get a keep-all reader (nothing is dropped by the recorder's history);
    // transient-local only when offered, so the writer's history is recorded too.
    rt::Qos q{offered.reliable, offered.transient_local, offered.reliable ? 0 : 100};
    dds_qos_t* rq = rt::make_dds_qos(q, true);
    t.reader = rt::check_dds(dds_create_reader(context_.participant(), context_.topic(name, desc), rq, nullptr),
                             "create reader for " + name);
    dds_delete_qos(rq);
    t.condition = dds_create_readcondition(t.reader, DDS_ANY_STATE);
    dds_waitset_attach(waitset_, t.condition, t.condition);
    by_condition_[t.condition] = &t;
    const std::string idl = idl_text(type);
    const uint16_t schema = writer_.add_schema(type, "omgidl", idl);
    t.channel = writer_.add_channel(schema, ros_name(name), "cdr", {{"offered_qos_profiles", qos_yaml_entry(offered)}});
    std::fprintf(stderr, "record: recording %s (%s, %s%s)\n", ros_name(name).c_str(), type.c_str(),
                 offered.reliable ? "reliable" : "best effort", offered.transient_local ? ", transient local" : "");
  }

  void take(RecordedTopic& t) {
    void* samples[64] = {nullptr};
    dds_sample_info_t infos[64];
    int n;
    while ((n = dds_take(t.reader, samples, infos, 64, 64)) > 0) {
      const uint64_t now = wall_ns();
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const std::vector<uint8_t> bytes = rt::serialize_cdr(t.descriptor, samples[i]);
        uint64_t publish = t.header ? header_stamp_ns(samples[i]) : 0;
        if (publish == 0 && infos[i].source_timestamp > 0) publish = static_cast<uint64_t>(infos[i].source_timestamp);
        writer_.write(t.channel, now, publish, bytes);
        ++t.messages;
        t.bytes += bytes.size();
      }
      dds_return_loan(t.reader, samples, n);
    }
  }

  rt::Context& context_;
  mcap::McapWriter& writer_;
  std::set<std::string> wanted_;
  bool all_;
  dds_guid_t own_;
  dds_entity_t waitset_ = 0, publications_ = 0, publications_cond_ = 0;
  std::map<std::string, RecordedTopic> topics_;
  std::map<dds_entity_t, RecordedTopic*> by_condition_;
  std::set<std::string> ignored_;
};

int run_record(std::vector<std::string> argv) {
  rt::block_termination_signals();
  for (auto& a : argv)
    if (a == "-o") a = "--output";
  cli::Args args(argv, {"all"});
  const std::string output = args.require("output");
  const bool all = args.flag("all");
  const double duration = args.get_double("duration", 0);
  const std::string compression = args.get("compression", "zstd");
  const long level = args.get_int("zstd-level", 1);
  const long chunk_size = args.get_int("chunk-size", 1 << 20);
  rt::ContextOptions co;
  co.domain_id = static_cast<int>(args.get_int("domain", -1));
  co.dds_config = args.get("dds-config", "");
  co.process_name = "kestrel-record";
  args.reject_unknown();
  if (compression != "zstd" && compression != "none") throw cli::UsageError("--compression must be zstd or none");
  if (level < 1 || level > 19) throw cli::UsageError("--zstd-level must be in 1..19");
  if (chunk_size < 256) throw cli::UsageError("--chunk-size must be >= 256 bytes");
  std::set<std::string> wanted;
  for (const auto& p : args.positionals()) wanted.insert(dds_name(p));
  if (wanted.empty() && !all) throw cli::UsageError("name topics to record or pass --all");

  rt::Context context(co);
  mcap::WriterOptions wo;
  wo.profile = "ros2";
  wo.library = "kestrel record (kestrel_mcap)";
  wo.compression = compression == "zstd" ? mcap::Compression::kZstd : mcap::Compression::kNone;
  wo.zstd_level = static_cast<int>(level);
  wo.chunk_size = static_cast<uint64_t>(chunk_size);
  mcap::McapWriter writer(output, wo);
  writer.add_metadata("recording", {{"domain", std::to_string(context.domain_id())},
                                    {"topics", all ? std::string("--all") : std::to_string(wanted.size())}});
  std::fprintf(stderr, "record: writing %s (domain %d, %s)\n", output.c_str(), context.domain_id(),
               compression.c_str());
  const auto t0 = std::chrono::steady_clock::now();
  uint64_t messages = 0, bytes = 0;
  {
    Recorder recorder(context, writer, wanted, all);
    recorder.run(duration);
    for (const auto& [name, t] : recorder.topics()) {
      std::printf("%-40s %8llu msgs %12llu bytes  %s\n", ros_name(name).c_str(),
                  static_cast<unsigned long long>(t.messages), static_cast<unsigned long long>(t.bytes),
                  t.type.c_str());
      messages += t.messages;
      bytes += t.bytes;
    }
  }
  writer.close();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("recorded %llu messages (%.3f MB) in %.2f s to %s\n", static_cast<unsigned long long>(messages),
              static_cast<double>(bytes) * 1e-6, s, output.c_str());
  return cli::kOk;
}

}  // namespace
}  // namespace kestrel::bag

KESTREL_REGISTER_COMMAND(
    "record", "record DDS topics to an MCAP file",
    "kestrel record -o FILE [TOPIC ...] [--all] [--duration S] [--compression zstd|none] [--zstd-level 1]\n"
    "               [--chunk-size BYTES] [--domain N] [--dds-config X]\n"
    "TOPIC is a ROS name (/odom) or DDS name (rt/odom); --all records every rt/ topic of a known type,\n"
    "including topics that appear later. Stops on SIGINT/SIGTERM or after --duration; the file is\n"
    "finalised (summary, CRCs) either way.\n",
    kestrel::bag::run_record);
