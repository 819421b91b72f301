// `kestrel play FILE`: publishes the messages of an MCAP file on DDS with their recorded timing.
// A damaged file is scanned (McapReader::scan): the damage is reported with its byte offsets and
// every intact chunk is still played.
#include <signal.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "bag_common.h"
#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/recorder/mcap.h"
#include "kestrel/rt/cdr.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/process.h"

namespace kestrel::bag {
namespace {

struct PlayedChannel {
  const dds_topic_descriptor_t* descriptor = nullptr;
  dds_entity_t writer = 0;
  std::string topic;
  uint64_t messages = 0;
  uint64_t errors = 0;
};

int run_play(std::vector<std::string> argv) {
  rt::block_termination_signals();
  cli::Args args(argv, {"loop"});
  if (args.positionals().size() != 1) throw cli::UsageError("expected one MCAP file");
  const std::string file = args.positionals()[0];
  const double rate = args.get_double("rate", 1.0);
  const bool loop = args.flag("loop");
  const double wait_s = args.get_double("wait", 5.0);
  std::set<std::string> topics;
  {
    std::istringstream in(args.get("topics", ""));
    std::string t;
    while (std::getline(in, t, ','))
      if (!t.empty()) topics.insert(ros_name(dds_name(t)));
  }
  rt::ContextOptions co;
  co.domain_id = static_cast<int>(args.get_int("domain", -1));
  co.dds_config = args.get("dds-config", "");
  co.process_name = "kestrel-play";
  args.reject_unknown();
  if (rate < 0 || !std::isfinite(rate)) throw cli::UsageError("--rate must be >= 0 (0 = as fast as possible)");

  mcap::McapReader reader(file);
  mcap::ReadFilter filter;
  filter.topics = topics;
  // A validating pass first: it finds the damage and every channel (also those whose summary is lost).
  const mcap::ScanReport report = reader.scan(nullptr, filter);
  for (const auto& d : report.damage)
    std::fprintf(stderr, "play: %s damaged at byte %llu (intact again at %llu): %s\n", file.c_str(),
                 static_cast<unsigned long long>(d.offset), static_cast<unsigned long long>(d.resume),
                 d.what.c_str());
  const bool damaged = !report.damage.empty() || report.truncated;
  std::string why;
  const bool indexed = !damaged && reader.read_summary(&why);
  if (damaged)
    std::fprintf(stderr, "play: playing the %llu intact messages in file order\n",
                 static_cast<unsigned long long>(report.messages));

  rt::Context context(co);
  std::map<uint16_t, PlayedChannel> channels;
  for (const auto& [id, ch] : reader.scanned_channels()) {
    if (!topics.empty() && !topics.count(ch.topic)) continue;
    if (ch.message_encoding != "cdr") {
      std::fprintf(stderr, "play: skipping %s: message encoding '%s' is not cdr\n", ch.topic.c_str(),
                   ch.message_encoding.c_str());
      continue;
    }
    const auto s = reader.scanned_schemas().find(ch.schema_id);
    const std::string type = s == reader.scanned_schemas().end() ? "" : s->second.name;
    const dds_topic_descriptor_t* desc = descriptor_for_schema(type);
    if (!desc) {
      std::fprintf(stderr, "play: skipping %s: schema '%s' is unknown to this Kestrel build\n", ch.topic.c_str(),
                   type.c_str());
      continue;
    }
    bool found = false;
    const auto md = ch.metadata.find("offered_qos_profiles");
    OfferedQos q = md == ch.metadata.end() ? OfferedQos{} : parse_qos_yaml(md->second, &found);
    if (!found) q = OfferedQos{};  // "state": reliable, volatile
    // Reliable volatile topics are published keep-all so a fast replay loses nothing;
    // transient-local keeps its depth (that is what late joiners see).
    rt::Qos wq{q.reliable, q.transient_local, q.keep_all || (q.reliable && !q.transient_local) ? 0 : q.depth};
    dds_qos_t* dq = rt::make_dds_qos(wq, false);
    PlayedChannel pc;
    pc.descriptor = desc;
    pc.topic = ch.topic;
    pc.writer = rt::check_dds(dds_create_writer(context.participant(), context.topic(dds_name(ch.topic), desc), dq,
                                                nullptr),
                              "create writer for " + ch.topic);
    dds_delete_qos(dq);
    channels[id] = pc;
    std::fprintf(stderr, "play: %s (%s, %s)\n", ch.topic.c_str(), desc->m_typename, wq.describe().c_str());
  }
  if (channels.empty()) {
    std::fprintf(stderr, "play: nothing to play\n");
    return damaged ? cli::kFailure : cli::kOk;
  }

  bool interrupted = false;
  auto sleep_or_signal = [&](std::chrono::steady_clock::duration d) {
    if (wait_for_termination_signal(std::chrono::duration<double>(d).count())) interrupted = true;
  };

  // Wait (bounded) until every writer has matched a reader.
  const auto wait_until = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
  while (!interrupted && std::chrono::steady_clock::now() < wait_until) {
    bool all_matched = true;
    for (auto& [id, pc] : channels) {
      dds_publication_matched_status_t st;
      if (dds_get_publication_matched_status(pc.writer, &st) < 0 || st.current_count == 0) all_matched = false;
    }
    if (all_matched) break;
    sleep_or_signal(std::chrono::milliseconds(20));
  }
  for (auto& [id, pc] : channels) {
    dds_publication_matched_status_t st;
    if (dds_get_publication_matched_status(pc.writer, &st) >= 0 && st.current_count == 0)
      std::fprintf(stderr, "play: %s has no subscriber after %.1f s; publishing anyway\n", pc.topic.c_str(), wait_s);
  }

  const auto t_start = std::chrono::steady_clock::now();
  uint64_t played = 0, bytes = 0;
  do {
    bool first = true;
    uint64_t log0 = 0;
    std::chrono::steady_clock::time_point wall0;
    uint64_t seen = 0;
    auto on_message = [&](const mcap::MessageView& m) {
      auto it = channels.find(m.channel->id);
      if (it == channels.end()) return true;
      if (first) {
        first = false;
        log0 = m.log_time_ns;
        wall0 = std::chrono::steady_clock::now();
      }
      if (rate > 0) {
        const double offset_s = m.log_time_ns > log0 ? static_cast<double>(m.log_time_ns - log0) * 1e-9 / rate : 0.0;
        const auto due = wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                     std::chrono::duration<double>(offset_s));
        sleep_or_signal(due - std::chrono::steady_clock::now());
      } else if ((++seen & 255) == 0) {
        sleep_or_signal(std::chrono::steady_clock::duration::zero());
      }
      if (interrupted) return false;
      PlayedChannel& pc = it->second;
      try {
        auto sample = rt::deserialize_cdr(pc.descriptor, m.data, m.size, file + ":" + pc.topic);
        rt::check_dds(dds_write(pc.writer, sample.get()), "write " + pc.topic);
        ++pc.messages;
        ++played;
        bytes += m.size;
      } catch (const InputError& e) {
        if (pc.errors++ == 0) std::fprintf(stderr, "play: dropping undecodable message: %s\n", e.what());
      }
      return true;
    };
    if (indexed)
      reader.read_messages(filter, on_message);
    else
      reader.scan(on_message, filter);
  } while (loop && !interrupted);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  for (auto& [id, pc] : channels) dds_wait_for_acks(pc.writer, DDS_SECS(5));
  for (auto& [id, pc] : channels)
    std::printf("%-40s %8llu msgs%s\n", pc.topic.c_str(), static_cast<unsigned long long>(pc.messages),
                pc.errors ? (" (" + std::to_string(pc.errors) + " undecodable)").c_str() : "");
  std::printf("played %llu messages (%.3f MB) in %.3f s: %.0f msg/s, %.1f MB/s%s\n",
              static_cast<unsigned long long>(played), static_cast<double>(bytes) * 1e-6, seconds,
              seconds > 0 ? static_cast<double>(played) / seconds : 0.0,
              seconds > 0 ? static_cast<double>(bytes) * 1e-6 / seconds : 0.0,
              damaged ? " (file damaged: intact part only)" : "");
  if (interrupted) return cli::kInterrupted;
  return damaged ? cli::kFailure : cli::kOk;
}

}  // namespace
}  // namespace kestrel::bag

KESTREL_REGISTER_COMMAND(
    "play", "publish the messages of an MCAP file on DDS",
    "kestrel play FILE [--rate X] [--topics a,b] [--loop] [--wait S] [--domain N] [--dds-config X]\n"
    "--rate scales the recorded timing (2 = twice as fast, 0 = as fast as possible; default 1).\n"
    "--wait: how long to wait for every topic to have a subscriber before starting (default 5 s).\n"
    "Exit 1 when the file is damaged (the damage is reported; the intact messages are played).\n",
    kestrel::bag::run_play);
