// `kestrel topic list | echo | hz`: introspection of any Kestrel (or ROS 2 on Cyclone) process
// on the same DDS domain, like the ros2 CLI. Types are learnt from discovery.
#include <signal.h>

#include <algorithm>
#include <cstring>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <thread>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/msgs.h"
#include "kestrel/rt/printer.h"
#include "kestrel/rt/process.h"
#include "kestrel/rt/qos.h"

namespace kestrel::launch {
namespace {

struct TopicInfo {
  std::string type;
  int publishers = 0;
  int subscribers = 0;
  bool writer_reliable = false;
  bool writer_transient_local = false;
};

rt::ContextOptions context_options(const cli::Args& args) {
  rt::ContextOptions o;
  o.domain_id = static_cast<int>(args.get_int("domain", -1));
  o.dds_config = args.get("dds-config", "");
  o.process_name = "kestrel-cli";
  if (!o.dds_config.empty() && o.domain_id < 0 && !std::getenv("KESTREL_DOMAIN_ID")) o.domain_id = 0;
  return o;
}

std::map<std::string, TopicInfo> discover(rt::Context& context, double wait_s) {
  std::map<std::string, TopicInfo> topics;
  const dds_entity_t pubs = dds_create_reader(context.participant(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
  const dds_entity_t subs = dds_create_reader(context.participant(), DDS_BUILTIN_TOPIC_DCPSSUBSCRIPTION, nullptr, nullptr);
  dds_guid_t own;
  dds_get_guid(context.participant(), &own);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
  while (std::chrono::steady_clock::now() < deadline) {
    for (dds_entity_t reader : {pubs, subs}) {
      void* samples[32] = {nullptr};
      dds_sample_info_t infos[32];
      const int n = dds_take(reader, samples, infos, 32, 32);
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(samples[i]);
        if (!ep->topic_name || std::memcmp(&ep->participant_key, &own, sizeof(own)) == 0) continue;
        TopicInfo& t = topics[ep->topic_name];
        t.type = ep->type_name ? ep->type_name : "";
        if (reader == pubs) {
          ++t.publishers;
          dds_reliability_kind_t rel;
          dds_duration_t block;
          if (dds_qget_reliability(ep->qos, &rel, &block)) t.writer_reliable = rel == DDS_RELIABILITY_RELIABLE;
          dds_durability_kind_t dur;
          if (dds_qget_durability(ep->qos, &dur)) t.writer_transient_local = dur == DDS_DURABILITY_TRANSIENT_LOCAL;
        } else {
          ++t.subscribers;
        }
      }
      if (n > 0) dds_return_loan(reader, samples, n);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  dds_delete(pubs);
  dds_delete(subs);
  return topics;
}

int run_topic_list(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json", "verbose"});
  const double wait = args.get_double("wait", 1.5);
  const bool json = args.flag("json");
  const bool verbose = args.flag("verbose");
  rt::Context context(context_options(args));
  args.reject_unknown();
  const auto topics = discover(context, wait);
  if (json) {
    std::printf("{\"domain\": %d, \"topics\": [", context.domain_id());
    bool first = true;
    for (const auto& kv : topics) {
      std::printf("%s{\"name\": \"%s\", \"type\": \"%s\", \"publishers\": %d, \"subscribers\": %d}", first ? "" : ", ",
                  kv.first.c_str(), kv.second.type.c_str(), kv.second.publishers, kv.second.subscribers);
      first = false;
    }
    std::printf("]}\n");
    return 0;
  }
  for (const auto& kv : topics) {
    if (verbose)
      std::printf("%-40s %-48s pubs %d subs %d\n", kv.first.c_str(), kv.second.type.c_str(), kv.second.publishers,
                  kv.second.subscribers);
    else
      std::printf("%s\n", kv.first.c_str());
  }
  return 0;
}

struct TopicReader {
  const dds_topic_descriptor_t* type = nullptr;
  dds_entity_t reader = 0;
};

TopicReader open_reader(rt::Context& context, const std::string& ros_or_dds_name, double wait_s,
                        bool replay_history) {
  std::string name = ros_or_dds_name;
  if (name.rfind("rt/", 0) != 0 && name.rfind("DCPS", 0) != 0) {
    while (!name.empty() && name.front() == '/') name.erase(name.begin());
    name = "rt/" + name;
  }
  std::map<std::string, TopicInfo> topics;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
  do {
    topics = discover(context, 0.3);
    if (topics.count(name) && topics[name].publishers > 0) break;
  } while (std::chrono::steady_clock::now() < deadline);
  auto it = topics.find(name);
  if (it == topics.end() || it->second.publishers == 0) {
    std::string known;
    for (const auto& kv : topics)
      if (kv.second.publishers) known += "\n  " + kv.first;
    throw std::runtime_error("no publisher of '" + name + "' discovered on domain " +
                             std::to_string(context.domain_id()) + " within " + std::to_string(wait_s) +
                             " s; published topics:" + (known.empty() ? std::string(" none") : known));
  }
  TopicReader r;
  r.type = rt::find_descriptor(it->second.type);
  if (!r.type)
    throw std::runtime_error("topic '" + name + "' has type '" + it->second.type +
                             "', which this Kestrel build does not know (a foreign or mismatched peer?)");
  // Match whatever the writer offers: best-effort readers accept reliable writers, and a
  // transient-local request (only if offered) replays the writer's history, e.g. the map.
  rt::Qos q{false, replay_history && it->second.writer_transient_local, 100};
  if (it->second.writer_transient_local) q.reliable = it->second.writer_reliable;
  dds_qos_t* qos = rt::make_dds_qos(q, false);
  const dds_entity_t topic = context.topic(name, r.type);
  r.reader = rt::check_dds(dds_create_reader(context.participant(), topic, qos, nullptr), "create reader");
  dds_delete_qos(qos);
  return r;
}

template <class Fn>
void take_loop(const TopicReader& r, double duration_s, Fn&& on_sample) {
  const dds_entity_t ws = dds_create_waitset(dds_get_participant(r.reader));
  const dds_entity_t cond = dds_create_readcondition(r.reader, DDS_ANY_STATE);
  dds_waitset_attach(ws, cond, cond);
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  const auto start = std::chrono::steady_clock::now();
  for (;;) {
    if (duration_s > 0 && std::chrono::steady_clock::now() - start > std::chrono::duration<double>(duration_s)) break;
    timespec zero{0, 0};
    if (sigtimedwait(&set, nullptr, &zero) > 0) break;
    dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(100));
    void* samples[16] = {nullptr};
    dds_sample_info_t infos[16];
    const int n = dds_take(r.reader, samples, infos, 16, 16);
    bool stop = false;
    for (int i = 0; i < n && !stop; ++i)
      if (infos[i].valid_data) stop = !on_sample(samples[i], infos[i]);
    if (n > 0) dds_return_loan(r.reader, samples, n);
    if (stop) break;
  }
  dds_delete(ws);
}

int run_topic_echo(const std::vector<std::string>& argv) {
  rt::block_termination_signals();
  cli::Args args(argv);
  if (args.positionals().size() != 1) throw cli::UsageError("expected one topic name");
  const long count = args.get_int("count", 0);
  const double wait = args.get_double("wait", 5.0);
  const double duration = args.get_double("duration", 0);
  rt::Context context(context_options(args));
  args.reject_unknown();
  const TopicReader r = open_reader(context, args.positionals()[0], wait, true);
  long printed = 0;
  take_loop(r, duration, [&](const void* sample, const dds_sample_info_t&) {
    std::printf("%s---\n", rt::format_message(r.type, sample).c_str());
    std::fflush(stdout);
    return !(count > 0 && ++printed >= count);
  });
  return count > 0 && printed < count ? cli::kFailure : cli::kOk;
}

int run_topic_hz(const std::vector<std::string>& argv) {
  rt::block_termination_signals();
  cli::Args args(argv, {"json"});
  if (args.positionals().size() != 1) throw cli::UsageError("expected one topic name");
  const double duration = args.get_double("duration", 0);
  const double wait = args.get_double("wait", 5.0);
  const bool json = args.flag("json");
  rt::Context context(context_options(args));
  args.reject_unknown();
  // No history replay: a burst of latched samples would inflate the rate.
  const TopicReader r = open_reader(context, args.positionals()[0], wait, false);
  std::vector<double> arrivals;
  auto last_report = std::chrono::steady_clock::now();
  auto report = [&](bool final_report) {
    if (arrivals.size() < 2) {
      if (!json) std::printf("no new messages\n");
      return;
    }
    std::vector<double> dt;
    for (size_t i = 1; i < arrivals.size(); ++i) dt.push_back(arrivals[i] - arrivals[i - 1]);
    double mean = 0;
    for (double d : dt) mean += d;
    mean /= static_cast<double>(dt.size());
    double var = 0;
    for (double d : dt) var += (d - mean) * (d - mean);
    const double sd = std::sqrt(var / static_cast<double>(dt.size()));
    const auto [mn, mx] = std::minmax_element(dt.begin(), dt.end());
    if (json && final_report)
      std::printf("{\"rate_hz\": %.4f, \"min_s\": %.6f, \"max_s\": %.6f, \"std_dev_s\": %.6f, \"window\": %zu}\n",
                  1.0 / mean, *mn, *mx, sd, dt.size());
    else if (!json)
      std::printf("average rate: %.3f\n\tmin: %.4fs max: %.4fs std dev: %.5fs window: %zu\n", 1.0 / mean, *mn, *mx, sd,
                  dt.size());
    std::fflush(stdout);
  };
  take_loop(r, duration, [&](const void*, const dds_sample_info_t&) {
    const auto now = std::chrono::steady_clock::now();
    arrivals.push_back(std::chrono::duration<double>(now.time_since_epoch()).count());
    if (arrivals.size() > 10000) arrivals.erase(arrivals.begin(), arrivals.begin() + 5000);
    if (now - last_report > std::chrono::seconds(1)) {
      last_report = now;
      report(false);
    }
    return true;
  });
  report(true);
  return arrivals.size() >= 2 ? cli::kOk : cli::kFailure;
}

constexpr const char* kCommonOptions =
    "  --domain N          DDS domain (default: $KESTREL_DOMAIN_ID or Cyclone's default)\n"
    "  --dds-config X      Cyclone XML file/URI (default: $CYCLONEDDS_URI)\n";

}  // namespace
}  // namespace kestrel::launch

KESTREL_REGISTER_COMMAND("topic list", "list topics seen on the DDS domain",
                         "kestrel topic list [--verbose] [--json] [--wait S]\n", kestrel::launch::run_topic_list);
KESTREL_REGISTER_COMMAND("topic echo", "print messages of a topic",
                         "kestrel topic echo TOPIC [--count N] [--duration S] [--wait S]\n"
                         "TOPIC is a ROS name (/planner/path) or a DDS name (rt/planner/path).\n",
                         kestrel::launch::run_topic_echo);
KESTREL_REGISTER_COMMAND("topic hz", "measure the publishing rate of a topic",
                         "kestrel topic hz TOPIC [--duration S] [--json]\n", kestrel::launch::run_topic_hz);
