// `kestrel bench dds`: latency and throughput through Kestrel's publisher/subscription, in one
// process (intra-process path) and between two processes (DDS), each reported beside raw
// `ddsperf` run on the same machine in the same invocation, and (latency) beside a plain
// Cyclone C API ping/pong with Kestrel's own type and QoS. Each baseline runs right before
// the Kestrel measurement it is compared with, so load changes skew the ratio little; with
// --repeat N every number is the median over N rounds and each ratio the median of the
// per-round ratios.
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <mutex>
#include <regex>
#include <thread>

#include "kestrel/common/cli.h"
#ifdef KESTREL_HAVE_SECURITY
#include "kestrel/security/keystore.h"
#endif
#include "kestrel/common/log.h"
#include "kestrel/rt/node.h"
#include "kestrel/rt/process.h"

namespace kestrel::launch {
namespace {

using Ping = kestrel_msg_dds__Ping_;
using Clock = std::chrono::steady_clock;
constexpr size_t kSmall = 1024;
constexpr size_t kStereo = 640 * 480 * 2;

// XCDR1 size of a Ping_ with `payload` bytes (u64 sequence, i64 stamp, u32 length, octets).
// ddsperf's KeyedSeq (u32 seq, i32 key, u32 length, octets) is given the same total, so both
// put the same number of bytes on the wire.
constexpr size_t ping_wire_bytes(size_t payload) { return 8 + 8 + 4 + payload; }

// ddsperf's data QoS: reliable keep-all, at most 10000 samples held (so a subscriber that
// falls behind throttles the publisher instead of growing its history without bound).
const rt::Qos kThroughputQos = rt::Qos::keep_all().limited(10000);

std::string self_exe() {
  char buf[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  buf[n > 0 ? n : 0] = '\0';
  return buf;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

std::shared_ptr<Ping> make_ping(size_t bytes, uint64_t seq) {
  auto m = rt::make_message<Ping>();
  rt::resize_sequence(m->payload, bytes);
  m->sequence_number = seq;
  return m;
}

// Runs a shell command and returns its stdout (stderr merged).
std::string capture(const std::string& cmd) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return out;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof(buf), p)) out.append(buf, n);
  pclose(p);
  return out;
}

struct DdsperfResult {
  bool available = false;
  double rtt_median_us = 0;      ///< full round trip (2x what ddsperf prints, see below)
  double printed_median_us = 0;  ///< ddsperf's own "50%" figure
  double rate_per_s = 0;
  std::string note;
};

// Raw ddsperf between two processes on `domain`: ping/pong RTT median at `size`, or pub/sub
// throughput (samples/s as reported by the subscriber).
DdsperfResult run_ddsperf(bool latency, size_t size, int domain, double duration) {
  DdsperfResult r;
  if (capture("command -v ddsperf").empty()) {
    r.note = "ddsperf not installed (cyclonedds-tools)";
    return r;
  }
  const std::string d = std::to_string(domain);
  const std::string secs = std::to_string(static_cast<int>(duration + 0.999));
  const std::string peer_secs = std::to_string(static_cast<int>(duration + 3));
  const std::string size_arg = std::to_string(size);
  std::string out;
  if (latency) {
    out = capture("(ddsperf -i " + d + " -D " + peer_secs + " pong waitset >/dev/null 2>&1 &); sleep 0.5; ddsperf -i " +
                  d + " -D " + secs + " ping size " + size_arg + " waitset");
    std::regex line(R"(size (\d+) mean [0-9.]+us min [0-9.]+us 50% ([0-9.]+)us)");
    std::vector<double> medians;
    for (std::sregex_iterator it(out.begin(), out.end(), line), end; it != end; ++it)
      medians.push_back(std::stod((*it)[2]));
    if (!medians.empty()) {
      r.available = true;
      // ddsperf records (t_pong_received - t_ping_sent) / 2 per pong (process_pong in
      // ddsperf.c): its "50%" is half a round trip. Kestrel and the raw C baseline time the
      // whole round trip, so the comparison uses twice the printed value.
      r.printed_median_us = median(medians);
      r.rtt_median_us = 2 * r.printed_median_us;
    }
  } else {
    out = capture("(ddsperf -i " + d + " -D " + peer_secs + " sub waitset > /tmp/kestrel-ddsperf-sub-" + d +
                  ".txt 2>&1 &); sleep 0.5; ddsperf -i " + d + " -D " + secs + " pub size " + size_arg +
                  " >/dev/null 2>&1; sleep 1.2; cat /tmp/kestrel-ddsperf-sub-" + d + ".txt; rm -f /tmp/kestrel-ddsperf-sub-" +
                  d + ".txt");
    std::regex line(R"(rate ([0-9.]+) (k?)S/s)");
    std::vector<double> rates;
    for (std::sregex_iterator it(out.begin(), out.end(), line), end; it != end; ++it)
      rates.push_back(std::stod((*it)[1]) * ((*it)[2] == "k" ? 1000.0 : 1.0));
    // Drop the first and last second (ramp-up and partial windows).
    if (rates.size() > 2) rates = std::vector<double>(rates.begin() + 1, rates.end() - 1);
    if (!rates.empty()) {
      r.available = true;
      r.rate_per_s = median(rates);
    }
  }
  if (!r.available) r.note = "could not parse ddsperf output";
  return r;
}

// CPU time of this whole process (every thread, Cyclone's included), seconds.
double process_cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

// A pong peer's last line: how many pings it echoed and the process CPU time per echo, the
// load-insensitive view of what one round trip costs on that side.
void print_pong_report(uint64_t echoed, double cpu_start_s) {
  const double cpu = process_cpu_s() - cpu_start_s;
  std::printf("{\"echoed\": %llu, \"cpu_us_per_echo\": %.3f}\n", static_cast<unsigned long long>(echoed),
              echoed ? cpu * 1e6 / static_cast<double>(echoed) : 0.0);
  std::fflush(stdout);
}

double pong_cpu_us(const std::string& peer_output) {
  const auto j = nlohmann::json::parse(peer_output, nullptr, false);
  return !j.is_discarded() && j.contains("cpu_us_per_echo") ? j["cpu_us_per_echo"].get<double>() : 0.0;
}

struct Peer {
  pid_t pid = -1;
  FILE* out = nullptr;
};

Peer start_peer(const std::string& role, size_t bytes, double duration, int domain) {
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error("pipe failed");
  Peer p;
  p.pid = fork();
  if (p.pid == 0) {
    dup2(fds[1], 1);
    close(fds[0]);
    const std::string exe = self_exe();
    const std::string b = std::to_string(bytes), d = std::to_string(duration), dom = std::to_string(domain);
    execl(exe.c_str(), exe.c_str(), "bench", "dds-peer", "--role", role.c_str(), "--bytes", b.c_str(), "--duration",
          d.c_str(), "--domain", dom.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(fds[1]);
  p.out = fdopen(fds[0], "r");
  return p;
}

std::string finish_peer(Peer& p, double timeout_s) {
  std::string text;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof(buf), p.out)) text.append(buf, n);
  fclose(p.out);
  const auto end = Clock::now() + std::chrono::duration<double>(timeout_s);
  int status = 0;
  while (waitpid(p.pid, &status, WNOHANG) == 0) {
    if (Clock::now() > end) {
      kill(p.pid, SIGKILL);
      waitpid(p.pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return text;
}

// Ping/pong RTT through Kestrel: either against a pong in this process or in a child. Like
// ddsperf, the next ping is sent from the callback that received the pong.
std::vector<double> kestrel_rtt(rt::Context& ctx, size_t bytes, double duration, bool local) {
  rt::Strand ponger("pong", ctx.participant()), pinger("ping", ctx.participant());
  std::shared_ptr<rt::Publisher<Ping>> pong_pub;
  std::shared_ptr<rt::Subscription<Ping>> pong_sub;
  if (local) {
    pong_pub = std::make_shared<rt::Publisher<Ping>>(ctx, "rt/bench/pong", rt::Qos::state());
    pong_sub = std::make_shared<rt::Subscription<Ping>>(ctx, "rt/bench/ping", rt::Qos::state(), &ponger,
                                                        [&](const rt::MessagePtr<Ping>& m) { pong_pub->publish(m); });
  }
  rt::Publisher<Ping> ping_pub(ctx, "rt/bench/ping", rt::Qos::state());
  std::vector<double> rtt_us;
  rtt_us.reserve(200000);
  std::atomic<bool> running{true};
  std::atomic<uint64_t> seq{0};
  std::atomic<int64_t> sent_ns{0};
  auto send_next = [&] {
    auto msg = make_ping(bytes, seq.fetch_add(1) + 1);
    sent_ns = rt::Clock::monotonic_ns();
    ping_pub.publish(msg);
  };
  rt::Subscription<Ping> sub(ctx, "rt/bench/pong", rt::Qos::state(), &pinger, [&](const rt::MessagePtr<Ping>& p) {
    if (p->sequence_number != seq.load()) return;
    rtt_us.push_back(static_cast<double>(rt::Clock::monotonic_ns() - sent_ns.load()) * 1e-3);
    if (running.load()) send_next();
  });
  if (!local && !ping_pub.wait_for_remote_subscribers(1, 10)) throw std::runtime_error("pong peer never matched");
  std::this_thread::sleep_for(std::chrono::milliseconds(local ? 0 : 300));
  const auto end = Clock::now() + std::chrono::duration<double>(duration);
  uint64_t last_count = 0;
  pinger.post(send_next);
  while (Clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    // A lost ping (e.g. before the pong's reader matched) restarts the chain.
    pinger.post([&] {
      if (rtt_us.size() == last_count) send_next();
      last_count = rtt_us.size();
    });
  }
  running = false;
  pinger.drain();
  pinger.stop();
  return rtt_us;
}

// Ping/pong on the plain Cyclone C API with Kestrel's type and QoS (reliable keep-last 10,
// XCDR1, ignore-local) and the same trigger (waitset on a read condition, take, write back):
// the baseline that isolates what Kestrel's runtime adds. The take buffer is reused, like
// ddsperf's reused loan.
struct RawPingPong {
  dds_entity_t reader = 0, writer = 0, waitset = 0;
  void* sample = nullptr;
  RawPingPong(rt::Context& ctx, const std::string& in_topic, const std::string& out_topic) {
    const dds_topic_descriptor_t* type = rt::TopicType<Ping>::descriptor();
    dds_qos_t* rq = rt::make_dds_qos(rt::Qos::state(), true);
    dds_qos_t* wq = rt::make_dds_qos(rt::Qos::state(), false);
    reader = dds_create_reader(ctx.participant(), ctx.topic(in_topic, type), rq, nullptr);
    writer = dds_create_writer(ctx.participant(), ctx.topic(out_topic, type), wq, nullptr);
    dds_delete_qos(rq);
    dds_delete_qos(wq);
    rt::check_dds(reader, "raw bench reader");
    rt::check_dds(writer, "raw bench writer");
    waitset = rt::check_dds(dds_create_waitset(ctx.participant()), "raw bench waitset");
    const dds_entity_t cond = rt::check_dds(dds_create_readcondition(reader, DDS_ANY_STATE), "raw readcondition");
    rt::check_dds(dds_waitset_attach(waitset, cond, 0), "raw waitset attach");
    sample = dds_alloc(type->m_size);
  }
  ~RawPingPong() {
    dds_delete(waitset);
    dds_delete(reader);  // also deletes its read condition
    dds_delete(writer);
    dds_sample_free(sample, rt::TopicType<Ping>::descriptor(), DDS_FREE_ALL);
  }
  RawPingPong(const RawPingPong&) = delete;
  RawPingPong& operator=(const RawPingPong&) = delete;
  bool wait(dds_duration_t timeout) const { return dds_waitset_wait(waitset, nullptr, 0, timeout) > 0; }
  // Takes one sample into the reused buffer; false when none is left.
  bool take(bool* valid) {
    dds_sample_info_t info;
    if (dds_take(reader, &sample, &info, 1, 1) <= 0) return false;
    *valid = info.valid_data;
    return true;
  }
  bool matched() const {
    dds_publication_matched_status_t p;
    dds_subscription_matched_status_t r;
    return dds_get_publication_matched_status(writer, &p) == 0 && p.current_count > 0 &&
           dds_get_subscription_matched_status(reader, &r) == 0 && r.current_count > 0;
  }
};

std::vector<double> raw_rtt(rt::Context& ctx, size_t bytes, double duration) {
  RawPingPong ep(ctx, "rt/bench/raw_pong", "rt/bench/raw_ping");
  const auto match_deadline = Clock::now() + std::chrono::seconds(10);
  while (!ep.matched()) {
    if (Clock::now() > match_deadline) throw std::runtime_error("raw pong peer never matched");
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::vector<double> rtt_us;
  rtt_us.reserve(200000);
  auto msg = make_ping(bytes, 0);
  int64_t sent_ns = 0;
  auto send_next = [&] {
    ++msg->sequence_number;
    sent_ns = rt::Clock::monotonic_ns();
    dds_write(ep.writer, msg.get());
  };
  const auto end = Clock::now() + std::chrono::duration<double>(duration);
  send_next();
  while (Clock::now() < end) {
    if (!ep.wait(DDS_MSECS(200))) {
      send_next();  // a lost ping restarts the chain
      continue;
    }
    bool valid = false;
    while (ep.take(&valid)) {
      if (!valid || static_cast<const Ping*>(ep.sample)->sequence_number != msg->sequence_number) continue;
      rtt_us.push_back(static_cast<double>(rt::Clock::monotonic_ns() - sent_ns) * 1e-3);
      send_next();
    }
  }
  return rtt_us;
}

// Throughput of `bytes`-sized samples to a sink in this process or in a child (samples/s).
// `qos` is the publisher's (the sink reads with the same profile); batching changes only the writer.
double kestrel_throughput(rt::Context& ctx, size_t bytes, double duration, bool local, int domain, const rt::Qos& qos,
                          bool* zero_copy) {
  rt::Strand sink_strand("sink", ctx.participant());
  std::atomic<uint64_t> received{0};
  std::atomic<bool> same_object{true};
  std::vector<std::shared_ptr<Ping>> pool;
  for (int i = 0; i < 4; ++i) pool.push_back(make_ping(bytes, 0));
  std::shared_ptr<rt::Subscription<Ping>> sub;
  if (local)
    sub = std::make_shared<rt::Subscription<Ping>>(ctx, "rt/bench/data", kThroughputQos, &sink_strand,
                                                   [&](const rt::MessagePtr<Ping>& p) {
                                                     bool found = false;
                                                     for (const auto& q : pool) found = found || q.get() == p.get();
                                                     if (!found) same_object = false;
                                                     ++received;
                                                   });
  Peer peer;
  if (!local) peer = start_peer("sink", bytes, duration, domain);
  rt::Publisher<Ping> pub(ctx, "rt/bench/data", qos);
  if (!local && !pub.wait_for_remote_subscribers(1, 10)) throw std::runtime_error("sink peer never matched");
  const auto start = Clock::now();
  const auto end = start + std::chrono::duration<double>(duration);
  uint64_t sent = 0;
  while (Clock::now() < end) {
    // Reusing a few immutable messages keeps allocation out of the measurement; a real
    // publisher allocates each frame, which costs the same in both paths.
    pub.publish(pool[sent % pool.size()]);
    ++sent;
    if (local) {
      // Bound the in-process queue (keep-all would grow without limit).
      while (sent - received.load() > 500) std::this_thread::yield();
    }
  }
  pub.flush();  // this thread is not a strand: send what a batched writer still holds
  if (local) {
    sink_strand.drain();
    const double secs = std::chrono::duration<double>(Clock::now() - start).count();
    if (zero_copy) *zero_copy = same_object.load() && received.load() > 0;
    return static_cast<double>(received.load()) / secs;
  }
  const std::string text = finish_peer(peer, duration + 10);
  const auto j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.contains("rate_per_s")) throw std::runtime_error("sink peer reported: " + text);
  return j["rate_per_s"].get<double>();
}

int run_peer(const std::vector<std::string>& argv) {
  rt::block_termination_signals();
  cli::Args args(argv);
  const std::string role = args.require("role");
  const double duration = args.get_double("duration", 3);
  args.get_int("bytes", 0);
  rt::ContextOptions o;
  o.domain_id = static_cast<int>(args.get_int("domain", -1));
  args.reject_unknown();
  rt::Context ctx(o);
  rt::Strand strand("peer", ctx.participant());
  const double cpu_start = process_cpu_s();
  if (role == "pong") {
    std::atomic<uint64_t> echoed{0};
    {
      rt::Publisher<Ping> pub(ctx, "rt/bench/pong", rt::Qos::state());
      rt::Subscription<Ping> sub(ctx, "rt/bench/ping", rt::Qos::state(), &strand, [&](const rt::MessagePtr<Ping>& m) {
        pub.publish(m);
        ++echoed;
      });
      std::this_thread::sleep_for(std::chrono::duration<double>(duration + 2));
    }
    print_pong_report(echoed.load(), cpu_start);
    return 0;
  }
  if (role == "raw-pong") {
    uint64_t echoed = 0;
    {
      RawPingPong ep(ctx, "rt/bench/raw_ping", "rt/bench/raw_pong");
      const auto end = Clock::now() + std::chrono::duration<double>(duration + 2);
      while (Clock::now() < end) {
        if (!ep.wait(DDS_MSECS(100))) continue;
        bool valid = false;
        while (ep.take(&valid))
          if (valid && dds_write(ep.writer, ep.sample) >= 0) ++echoed;
      }
    }
    print_pong_report(echoed, cpu_start);
    return 0;
  }
  if (role != "sink") throw cli::UsageError("--role must be pong, raw-pong or sink");
  std::atomic<uint64_t> count{0};
  std::atomic<int64_t> first_ns{0}, last_ns{0};
  rt::Subscription<Ping> sub(ctx, "rt/bench/data", kThroughputQos, &strand, [&](const rt::MessagePtr<Ping>&) {
    const int64_t now = rt::Clock::monotonic_ns();
    if (count.fetch_add(1) == 0) first_ns = now;
    last_ns = now;
  });
  const auto end = Clock::now() + std::chrono::duration<double>(duration + 8);
  // Stop once data has flowed and then stopped for 0.5 s.
  while (Clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (count.load() > 0 && rt::Clock::monotonic_ns() - last_ns.load() > 500000000) break;
  }
  const double secs = static_cast<double>(last_ns.load() - first_ns.load()) * 1e-9;
  const uint64_t n = count.load();
  std::printf("{\"received\": %llu, \"rate_per_s\": %.3f}\n", static_cast<unsigned long long>(n),
              secs > 0 && n > 1 ? static_cast<double>(n - 1) / secs : 0.0);
  std::fflush(stdout);
  return 0;
}

// One round of every measurement; each baseline right before its Kestrel counterpart.
struct Round {
  double k_rtt_local = 0, k_rtt_remote = 0, raw_rtt = 0, dp_rtt = 0, dp_rtt_printed = 0;
  size_t rtt_samples = 0, raw_samples = 0;
  double k_pong_cpu_us = 0, raw_pong_cpu_us = 0;  // pong process CPU per round trip
  double dp_thr = 0, k_thr = 0, k_thr_unbatched = 0, k_thr_local = 0;
  double dp_stereo = 0, k_stereo = 0, k_stereo_local = 0;
  bool zero_copy = false, ddsperf_ok = true;
  std::string ddsperf_note;
};

Round run_round(rt::Context& ctx, int domain, double duration, const std::function<void(const char*)>& progress) {
  Round r;
  auto note = [&](const DdsperfResult& d) {
    if (!d.available) r.ddsperf_ok = false;
    if (!d.note.empty()) r.ddsperf_note = d.note;
  };
  const size_t small_wire = ping_wire_bytes(kSmall), stereo_wire = ping_wire_bytes(kStereo);

  progress("ddsperf ping/pong 1 KiB");
  const DdsperfResult dp_lat = run_ddsperf(true, small_wire, domain + 1, duration);
  note(dp_lat);
  r.dp_rtt = dp_lat.rtt_median_us;
  r.dp_rtt_printed = dp_lat.printed_median_us;
  progress("raw Cyclone C ping/pong 1 KiB, two processes");
  {
    Peer pong = start_peer("raw-pong", kSmall, duration, domain);
    const auto raw = raw_rtt(ctx, kSmall, duration);
    r.raw_pong_cpu_us = pong_cpu_us(finish_peer(pong, 10));
    r.raw_rtt = median(raw);
    r.raw_samples = raw.size();
  }
  progress("kestrel ping/pong 1 KiB, two processes");
  {
    Peer pong = start_peer("pong", kSmall, duration, domain);
    const auto remote = kestrel_rtt(ctx, kSmall, duration, false);
    r.k_pong_cpu_us = pong_cpu_us(finish_peer(pong, 10));
    r.k_rtt_remote = median(remote);
    r.rtt_samples = remote.size();
  }
  progress("kestrel ping/pong 1 KiB, one process");
  r.k_rtt_local = median(kestrel_rtt(ctx, kSmall, duration, true));

  progress("ddsperf pub/sub 1 KiB");
  const DdsperfResult dp_thr = run_ddsperf(false, small_wire, domain + 2, duration);
  note(dp_thr);
  r.dp_thr = dp_thr.rate_per_s;
  progress("kestrel throughput 1 KiB, two processes, batched writer");
  r.k_thr = kestrel_throughput(ctx, kSmall, duration, false, domain, kThroughputQos.batched(), nullptr);
  progress("kestrel throughput 1 KiB, two processes, unbatched writer");
  r.k_thr_unbatched = kestrel_throughput(ctx, kSmall, duration, false, domain, kThroughputQos, nullptr);

  progress("ddsperf pub/sub stereo frame");
  const DdsperfResult dp_stereo = run_ddsperf(false, stereo_wire, domain + 3, duration);
  note(dp_stereo);
  r.dp_stereo = dp_stereo.rate_per_s;
  progress("kestrel throughput stereo frame, two processes");
  r.k_stereo = kestrel_throughput(ctx, kStereo, duration, false, domain, kThroughputQos, nullptr);
  progress("kestrel throughput stereo frame, one process");
  r.k_stereo_local = kestrel_throughput(ctx, kStereo, duration, true, domain, kThroughputQos, &r.zero_copy);
  progress("kestrel throughput 1 KiB, one process");
  r.k_thr_local = kestrel_throughput(ctx, kSmall, duration, true, domain, kThroughputQos, nullptr);
  return r;
}

#ifdef KESTREL_HAVE_SECURITY
// The cost of DDS-Security: the same Kestrel two-process measurements on a plain participant
// and on a participant with the `onboard` identity of a fresh key store (AES-GCM payload and
// metadata, signed+encrypted discovery), run one after the other.
struct SecureRow {
  double rtt_us = 0, thr_per_s = 0, stereo_hz = 0;
};

SecureRow measure_two_process(rt::Context& ctx, int domain, double duration) {
  SecureRow row;
  {
    Peer pong = start_peer("pong", kSmall, duration, domain);
    row.rtt_us = median(kestrel_rtt(ctx, kSmall, duration, false));
    finish_peer(pong, 10);
  }
  row.thr_per_s = kestrel_throughput(ctx, kSmall, duration, false, domain, kThroughputQos.batched(), nullptr);
  row.stereo_hz = kestrel_throughput(ctx, kStereo, duration, false, domain, kThroughputQos, nullptr);
  return row;
}

std::string base_config_from_env() {
  const std::string s = security::base_config_from_environment();
  if (s.empty())
    throw cli::UsageError("--secure derives the secure config from the file in CYCLONEDDS_URI: run with "
                          "CYCLONEDDS_URI=file://$PWD/config/cyclonedds/loopback.xml");
  return s;
}

int run_secure_bench(rt::Context& plain, int domain, double duration, long repeat, bool json,
                     const std::function<void(const char*)>& progress, const std::string& protection) {
  security::KeystoreOptions ko;
  ko.base_config_path = base_config_from_env();
  ko.roles = security::select_roles("onboard");
  ko.protection = security::parse_protection(protection);
  ko.validity_days = 2;
  ko.overwrite = true;
  char tmpl[] = "/tmp/kestrel-bench-secure-XXXXXX";
  if (!mkdtemp(tmpl)) throw std::runtime_error("mkdtemp failed");
  const auto store = security::create_keystore(std::string(tmpl) + "/keys", ko);
  const std::string secure_config = store.role_configs.front();

  std::vector<SecureRow> plain_rows, secure_rows;
  const std::string saved_uri = std::getenv("CYCLONEDDS_URI");
  // Domains apart from the plain run's so secure and plain participants never meet.
  const int secure_domain = domain + 5;
  rt::ContextOptions so;
  so.domain_id = secure_domain;
  so.dds_config = secure_config;
  rt::Context secure_ctx(so);
  for (long i = 0; i < repeat; ++i) {
    progress("kestrel two processes, plain participants");
    plain_rows.push_back(measure_two_process(plain, domain, duration));
    progress("kestrel two processes, DDS-Security (onboard identity)");
    setenv("CYCLONEDDS_URI", ("file://" + secure_config).c_str(), 1);  // the peer inherits it
    secure_rows.push_back(measure_two_process(secure_ctx, secure_domain, duration));
    setenv("CYCLONEDDS_URI", saved_uri.c_str(), 1);
  }
  auto med = [](const std::vector<SecureRow>& rows, double SecureRow::*field) {
    std::vector<double> v;
    for (const auto& r : rows) v.push_back(r.*field);
    return median(v);
  };
  const double p_rtt = med(plain_rows, &SecureRow::rtt_us), s_rtt = med(secure_rows, &SecureRow::rtt_us);
  const double p_thr = med(plain_rows, &SecureRow::thr_per_s), s_thr = med(secure_rows, &SecureRow::thr_per_s);
  const double p_st = med(plain_rows, &SecureRow::stereo_hz), s_st = med(secure_rows, &SecureRow::stereo_hz);
  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  nlohmann::json report = {
      {"protection", protection},
      {"repeat", repeat},
      {"duration_s", duration},
      {"rtt_1k_us", {{"plain", p_rtt}, {"secure", s_rtt}, {"ratio_secure_over_plain", ratio(s_rtt, p_rtt)}}},
      {"throughput_1k_per_s", {{"plain", p_thr}, {"secure", s_thr}, {"ratio_secure_over_plain", ratio(s_thr, p_thr)}}},
      {"stereo_frame_hz", {{"plain", p_st}, {"secure", s_st}, {"ratio_secure_over_plain", ratio(s_st, p_st)}}}};
  std::error_code ec;
  std::filesystem::remove_all(tmpl, ec);
  if (json) {
    std::printf("%s\n", report.dump(2).c_str());
    return 0;
  }
  std::printf("DDS-Security cost (protection %s), Kestrel two processes, medians over %ld round(s) of %.1f s\n",
              protection.c_str(), repeat, duration);
  std::printf("                          plain        secure     secure/plain\n");
  std::printf("RTT 1 KiB median (us) %9.1f  %12.1f  %10.2f\n", p_rtt, s_rtt, ratio(s_rtt, p_rtt));
  std::printf("1 KiB samples/s       %9.0f  %12.0f  %10.2f\n", p_thr, s_thr, ratio(s_thr, p_thr));
  std::printf("stereo frames/s       %9.1f  %12.1f  %10.2f\n", p_st, s_st, ratio(s_st, p_st));
  return 0;
}
#endif

// What each row measures, printed with the results so a reader can check like-for-like.
nlohmann::json configurations() {
  const std::string small = std::to_string(ping_wire_bytes(kSmall)) + " B serialised";
  const std::string stereo = std::to_string(ping_wire_bytes(kStereo)) + " B serialised";
  return {
      {"kestrel_rtt", "kestrel::msg Ping_ (keyless, " + small + "), Qos::state() = " + rt::Qos::state().describe() +
                          ", XCDR1; callback on the component strand (own waitset), next ping sent from the "
                          "pong callback; full round trip, median"},
      {"raw_cyclone_rtt", "plain Cyclone C API, same type/QoS/trigger as kestrel_rtt (waitset on a read "
                          "condition, dds_take into a reused buffer, dds_write); full round trip, median"},
      {"ddsperf_rtt", "ddsperf ping/pong waitset, KeyedSeq (keyed, " + small +
                          "), reliable keep-last 1; ddsperf prints half the round trip, shown x2"},
      {"kestrel_throughput_1k", "Ping_ " + small + ", " + kThroughputQos.batched().describe() +
                                    "; rate counted by the subscriber process (unbatched writer also shown)"},
      {"ddsperf_throughput_1k", "ddsperf pub/sub waitset, KeyedSeq " + small +
                                    ", reliable keep-all, max 10000 samples; ddsperf always batches writes "
                                    "(dds_write_set_batch(true)); subscriber's rate, median of 1 s windows"},
      {"stereo", "Ping_ " + stereo + ", " + kThroughputQos.describe() + " (unbatched; fragmented anyway) vs "
                                          "ddsperf KeyedSeq " + stereo},
      {"one_process", "intra-process bus: the published shared_ptr handed to the subscriber's strand, no DDS"}};
}

int run_bench_dds(const std::vector<std::string>& argv) {
  rt::block_termination_signals();
  cli::Args args(argv, {"json", "secure"});
  const bool json = args.flag("json");
  const bool secure = args.flag("secure");
  const std::string protection = args.get("protection", "encrypt");
  const double duration = args.get_double("duration", 3.0);
  const long repeat = args.get_int("repeat", 1);
  int domain = static_cast<int>(args.get_int("domain", -1));
  args.reject_unknown();
  if (!(duration > 0)) throw cli::UsageError("--duration must be > 0");
  if (repeat < 1 || repeat > 50) throw cli::UsageError("--repeat must be in [1, 50]");
  if (domain < 0) domain = std::getenv("KESTREL_DOMAIN_ID") ? std::atoi(std::getenv("KESTREL_DOMAIN_ID")) : 42;
  if (!std::getenv("CYCLONEDDS_URI"))
    KLOG_WARN("bench", "CYCLONEDDS_URI not set: Cyclone uses its default interface; for loopback numbers run with "
                       "CYCLONEDDS_URI=file://$PWD/config/cyclonedds/loopback.xml");
  log::set_level(log::Level::kWarn);
  auto progress = [&](const char* what) {
    if (!json) std::fprintf(stderr, "bench dds: %s...\n", what);
  };

  rt::ContextOptions o;
  o.domain_id = domain;
  rt::Context ctx(o);
  if (secure) {
#ifdef KESTREL_HAVE_SECURITY
    return run_secure_bench(ctx, domain, duration, repeat, json, progress, protection);
#else
    throw cli::UsageError("--secure needs the security component (components/security) in the build");
#endif
  }
  std::vector<Round> rounds;
  for (long i = 0; i < repeat; ++i) {
    if (!json && repeat > 1) std::fprintf(stderr, "bench dds: round %ld of %ld\n", i + 1, repeat);
    rounds.push_back(run_round(ctx, domain, duration, progress));
  }

  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  auto med = [&](auto field) {
    std::vector<double> v;
    for (const auto& r : rounds) v.push_back(field(r));
    return median(v);
  };
  const double k_rtt_remote = med([](const Round& r) { return r.k_rtt_remote; });
  const double k_rtt_local = med([](const Round& r) { return r.k_rtt_local; });
  const double raw_rtt = med([](const Round& r) { return r.raw_rtt; });
  const double dp_rtt = med([](const Round& r) { return r.dp_rtt; });
  const double k_thr = med([](const Round& r) { return r.k_thr; });
  const double k_thr_unbatched = med([](const Round& r) { return r.k_thr_unbatched; });
  const double k_thr_local = med([](const Round& r) { return r.k_thr_local; });
  const double dp_thr = med([](const Round& r) { return r.dp_thr; });
  const double k_stereo = med([](const Round& r) { return r.k_stereo; });
  const double k_stereo_local = med([](const Round& r) { return r.k_stereo_local; });
  const double dp_stereo = med([](const Round& r) { return r.dp_stereo; });
  const double k_pong_cpu = med([](const Round& r) { return r.k_pong_cpu_us; });
  const double raw_pong_cpu = med([](const Round& r) { return r.raw_pong_cpu_us; });
  const double lat_ratio = med([&](const Round& r) { return ratio(r.k_rtt_remote, r.dp_rtt); });
  const double lat_ratio_raw = med([&](const Round& r) { return ratio(r.k_rtt_remote, r.raw_rtt); });
  const double raw_over_dp = med([&](const Round& r) { return ratio(r.raw_rtt, r.dp_rtt); });
  const double thr_ratio = med([&](const Round& r) { return ratio(r.k_thr, r.dp_thr); });
  const double thr_ratio_unbatched = med([&](const Round& r) { return ratio(r.k_thr_unbatched, r.dp_thr); });
  const double stereo_ratio = med([&](const Round& r) { return ratio(r.k_stereo, r.dp_stereo); });
  bool zero_copy = true, ddsperf_ok = true;
  std::string ddsperf_note;
  for (const auto& r : rounds) {
    zero_copy = zero_copy && r.zero_copy;
    ddsperf_ok = ddsperf_ok && r.ddsperf_ok;
    if (!r.ddsperf_note.empty()) ddsperf_note = r.ddsperf_note;
  }

  nlohmann::json report;
  report["duration_s"] = duration;
  report["repeat"] = repeat;
  report["domain"] = domain;
  report["latency_1k"] = {{"kestrel_one_process_rtt_median_us", k_rtt_local},
                          {"kestrel_two_process_rtt_median_us", k_rtt_remote},
                          {"raw_cyclone_rtt_median_us", raw_rtt},
                          {"ddsperf_rtt_median_us", dp_rtt},
                          {"ddsperf_printed_median_us", med([](const Round& r) { return r.dp_rtt_printed; })},
                          {"ratio_kestrel_over_ddsperf", lat_ratio},
                          {"ratio_kestrel_over_raw_cyclone", lat_ratio_raw},
                          {"ratio_raw_cyclone_over_ddsperf", raw_over_dp},
                          {"kestrel_pong_cpu_us_per_rtt", k_pong_cpu},
                          {"raw_cyclone_pong_cpu_us_per_rtt", raw_pong_cpu},
                          {"samples", rounds.back().rtt_samples}};
  report["throughput_1k"] = {{"kestrel_two_process_per_s", k_thr},
                             {"kestrel_two_process_unbatched_per_s", k_thr_unbatched},
                             {"kestrel_one_process_per_s", k_thr_local},
                             {"ddsperf_per_s", dp_thr},
                             {"ratio_kestrel_over_ddsperf", thr_ratio},
                             {"ratio_unbatched_over_ddsperf", thr_ratio_unbatched}};
  report["throughput_stereo_frame"] = {{"bytes", kStereo},
                                       {"kestrel_two_process_hz", k_stereo},
                                       {"kestrel_one_process_hz", k_stereo_local},
                                       {"one_process_zero_copy", zero_copy},
                                       {"ddsperf_hz", dp_stereo},
                                       {"ratio_kestrel_over_ddsperf", stereo_ratio}};
  report["configurations"] = configurations();
  report["ddsperf_available"] = ddsperf_ok;
  if (!ddsperf_note.empty()) report["ddsperf_note"] = ddsperf_note;
  const bool pass = ddsperf_ok && lat_ratio <= 1.5 && thr_ratio >= 0.7 && k_stereo >= 200 && k_stereo_local >= 10000 &&
                    zero_copy;
  report["meets_targets"] = pass;
  if (json) {
    std::printf("%s\n", report.dump(2).c_str());
    return 0;
  }
  std::printf("medians over %ld round(s) of %.1f s per measurement\n", repeat, duration);
  std::printf("                          kestrel(1 proc)  kestrel(2 proc)  raw C(2 proc)  ddsperf(2 proc)  ratio\n");
  std::printf("RTT 1 KiB median (us)     %15.1f  %15.1f  %13.1f  %15.1f  %5.2f  (vs raw C %.2f)\n", k_rtt_local,
              k_rtt_remote, raw_rtt, dp_rtt, lat_ratio, lat_ratio_raw);
  std::printf("1 KiB samples/s, batched  %15.0f  %15.0f  %13s  %15.0f  %5.2f\n", k_thr_local, k_thr, "-", dp_thr,
              thr_ratio);
  std::printf("1 KiB samples/s, unbatched%15s  %15.0f  %13s  %15s  %5.2f\n", "", k_thr_unbatched, "-", "",
              thr_ratio_unbatched);
  std::printf("stereo frame (600 KiB)/s  %15.0f  %15.1f  %13s  %15.1f  %5.2f\n", k_stereo_local, k_stereo, "-",
              dp_stereo, stereo_ratio);
  std::printf("ddsperf prints half the RTT (%.1f us); shown x2. raw C / ddsperf RTT = %.2f\n",
              med([](const Round& r) { return r.dp_rtt_printed; }), raw_over_dp);
  std::printf("pong process CPU per round trip: kestrel %.1f us, raw C %.1f us\n", k_pong_cpu, raw_pong_cpu);
  std::printf("one-process stereo frames delivered without copy: %s\n", zero_copy ? "yes" : "NO");
  std::printf("configurations:\n");
  for (const auto& kv : report["configurations"].items())
    std::printf("  %-22s %s\n", kv.key().c_str(), kv.value().get<std::string>().c_str());
  if (!ddsperf_note.empty()) std::printf("ddsperf: %s\n", ddsperf_note.c_str());
  std::printf("targets (latency <= 1.5x, throughput >= 0.7x, stereo >= 200 Hz, local >= 10 kHz): %s\n",
              pass ? "met" : "NOT met");
  return 0;
}

}  // namespace
}  // namespace kestrel::launch

KESTREL_REGISTER_COMMAND("bench dds", "DDS latency/throughput through Kestrel vs raw ddsperf",
                         "kestrel bench dds [--duration S] [--repeat N] [--domain N] [--json] [--secure [--protection encrypt|sign|none]]\n"
                         "--secure: Kestrel two-process RTT/throughput on plain vs DDS-Security participants (a fresh\n"
                         "key store made like `kestrel security init`), secure/plain ratios.\n"
                         "Run with CYCLONEDDS_URI=file://$PWD/config/cyclonedds/loopback.xml for loopback numbers.\n"
                         "Uses domains N..N+3, and N+5 with --secure (N = --domain or $KESTREL_DOMAIN_ID or 42).",
                         kestrel::launch::run_bench_dds);
KESTREL_REGISTER_COMMAND("bench dds-peer", "(internal) peer process of `kestrel bench dds`",
                         "kestrel bench dds-peer --role pong|raw-pong|sink --duration S --domain N",
                         kestrel::launch::run_peer);
