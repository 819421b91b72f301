// `kestrel bench dds`: latency and throughput through Kestrel's publisher/subscription, in one
// process (intra-process path) and between two processes (DDS), each reported beside raw
// `ddsperf` run on the same machine in the same invocation.
#include <signal.h>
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
#include <mutex>
#include <regex>
#include <thread>

#include "kestrel/common/cli.h"
#include "kestrel/common/log.h"
#include "kestrel/rt/node.h"
#include "kestrel/rt/process.h"

namespace kestrel::launch {
namespace {

using Ping = kestrel_msg_dds__Ping_;
using Clock = std::chrono::steady_clock;
constexpr size_t kSmall = 1024;
constexpr size_t kStereo = 640 * 480 * 2;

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
  double rtt_median_us = 0;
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
      r.rtt_median_us = median(medians);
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

// Throughput of `bytes`-sized samples to a sink in this process or in a child (samples/s).
double kestrel_throughput(rt::Context& ctx, size_t bytes, double duration, bool local, int domain, bool* zero_copy) {
  rt::Strand sink_strand("sink", ctx.participant());
  std::atomic<uint64_t> received{0};
  std::atomic<bool> same_object{true};
  std::vector<std::shared_ptr<Ping>> pool;
  for (int i = 0; i < 4; ++i) pool.push_back(make_ping(bytes, 0));
  std::shared_ptr<rt::Subscription<Ping>> sub;
  if (local)
    sub = std::make_shared<rt::Subscription<Ping>>(ctx, "rt/bench/data", rt::Qos::keep_all(), &sink_strand,
                                                   [&](const rt::MessagePtr<Ping>& p) {
                                                     bool found = false;
                                                     for (const auto& q : pool) found = found || q.get() == p.get();
                                                     if (!found) same_object = false;
                                                     ++received;
                                                   });
  Peer peer;
  if (!local) peer = start_peer("sink", bytes, duration, domain);
  rt::Publisher<Ping> pub(ctx, "rt/bench/data", rt::Qos::keep_all());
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
  if (role == "pong") {
    rt::Publisher<Ping> pub(ctx, "rt/bench/pong", rt::Qos::state());
    rt::Subscription<Ping> sub(ctx, "rt/bench/ping", rt::Qos::state(), &strand,
                               [&](const rt::MessagePtr<Ping>& m) { pub.publish(m); });
    std::this_thread::sleep_for(std::chrono::duration<double>(duration + 2));
    return 0;
  }
  std::atomic<uint64_t> count{0};
  std::atomic<int64_t> first_ns{0}, last_ns{0};
  rt::Subscription<Ping> sub(ctx, "rt/bench/data", rt::Qos::keep_all(), &strand, [&](const rt::MessagePtr<Ping>&) {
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

int run_bench_dds(const std::vector<std::string>& argv) {
  rt::block_termination_signals();
  cli::Args args(argv, {"json"});
  const bool json = args.flag("json");
  const double duration = args.get_double("duration", 3.0);
  int domain = static_cast<int>(args.get_int("domain", -1));
  args.reject_unknown();
  if (domain < 0) domain = std::getenv("KESTREL_DOMAIN_ID") ? std::atoi(std::getenv("KESTREL_DOMAIN_ID")) : 42;
  if (!std::getenv("CYCLONEDDS_URI"))
    KLOG_WARN("bench", "CYCLONEDDS_URI not set: Cyclone uses its default interface; for loopback numbers run with "
                       "CYCLONEDDS_URI=file://$PWD/config/cyclonedds/loopback.xml");
  log::set_level(log::Level::kWarn);
  nlohmann::json report;
  report["duration_s"] = duration;
  report["domain"] = domain;
  auto progress = [&](const char* what) {
    if (!json) std::fprintf(stderr, "bench dds: %s...\n", what);
  };

  // Raw ddsperf first, on its own domains so nothing else competes.
  progress("ddsperf ping/pong 1 KiB");
  const DdsperfResult raw_lat = run_ddsperf(true, kSmall, domain + 1, duration);
  progress("ddsperf pub/sub 1 KiB");
  const DdsperfResult raw_thr = run_ddsperf(false, kSmall, domain + 2, duration);
  progress("ddsperf pub/sub stereo frame");
  const DdsperfResult raw_stereo = run_ddsperf(false, kStereo, domain + 3, duration);

  rt::ContextOptions o;
  o.domain_id = domain;
  rt::Context ctx(o);
  progress("kestrel ping/pong 1 KiB, one process");
  const auto local_rtt = kestrel_rtt(ctx, kSmall, duration, true);
  progress("kestrel ping/pong 1 KiB, two processes");
  Peer pong = start_peer("pong", kSmall, duration, domain);
  const auto remote_rtt = kestrel_rtt(ctx, kSmall, duration, false);
  kill(pong.pid, SIGTERM);
  finish_peer(pong, 5);
  progress("kestrel throughput 1 KiB, two processes");
  const double thr_small = kestrel_throughput(ctx, kSmall, duration, false, domain, nullptr);
  progress("kestrel throughput stereo frame, two processes");
  const double thr_stereo = kestrel_throughput(ctx, kStereo, duration, false, domain, nullptr);
  progress("kestrel throughput stereo frame, one process");
  bool zero_copy = false;
  const double thr_stereo_local = kestrel_throughput(ctx, kStereo, duration, true, domain, &zero_copy);
  progress("kestrel throughput 1 KiB, one process");
  const double thr_small_local = kestrel_throughput(ctx, kSmall, duration, true, domain, nullptr);

  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  report["latency_1k"] = {{"kestrel_one_process_rtt_median_us", median(local_rtt)},
                          {"kestrel_two_process_rtt_median_us", median(remote_rtt)},
                          {"ddsperf_rtt_median_us", raw_lat.rtt_median_us},
                          {"ratio_kestrel_over_ddsperf", ratio(median(remote_rtt), raw_lat.rtt_median_us)},
                          {"samples", remote_rtt.size()}};
  report["throughput_1k"] = {{"kestrel_two_process_per_s", thr_small},
                             {"kestrel_one_process_per_s", thr_small_local},
                             {"ddsperf_per_s", raw_thr.rate_per_s},
                             {"ratio_kestrel_over_ddsperf", ratio(thr_small, raw_thr.rate_per_s)}};
  report["throughput_stereo_frame"] = {{"bytes", kStereo},
                                       {"kestrel_two_process_hz", thr_stereo},
                                       {"kestrel_one_process_hz", thr_stereo_local},
                                       {"one_process_zero_copy", zero_copy},
                                       {"ddsperf_hz", raw_stereo.rate_per_s},
                                       {"ratio_kestrel_over_ddsperf", ratio(thr_stereo, raw_stereo.rate_per_s)}};
  report["ddsperf_available"] = raw_lat.available && raw_thr.available;
  if (!raw_lat.note.empty()) report["ddsperf_note"] = raw_lat.note;
  const bool pass = report["latency_1k"]["ratio_kestrel_over_ddsperf"].get<double>() <= 1.5 &&
                    report["throughput_1k"]["ratio_kestrel_over_ddsperf"].get<double>() >= 0.7 && thr_stereo >= 200 &&
                    thr_stereo_local >= 10000 && zero_copy;
  report["meets_targets"] = pass;
  if (json) {
    std::printf("%s\n", report.dump(2).c_str());
  } else {
    std::printf("                         kestrel(1 proc)  kestrel(2 proc)  ddsperf(2 proc)  ratio\n");
    std::printf("RTT 1 KiB median (us)    %15.1f  %15.1f  %15.1f  %5.2f\n", median(local_rtt), median(remote_rtt),
                raw_lat.rtt_median_us, ratio(median(remote_rtt), raw_lat.rtt_median_us));
    std::printf("1 KiB samples/s          %15.0f  %15.0f  %15.0f  %5.2f\n", thr_small_local, thr_small,
                raw_thr.rate_per_s, ratio(thr_small, raw_thr.rate_per_s));
    std::printf("stereo frame (600 KiB)/s %15.0f  %15.1f  %15.1f  %5.2f\n", thr_stereo_local, thr_stereo,
                raw_stereo.rate_per_s, ratio(thr_stereo, raw_stereo.rate_per_s));
    std::printf("one-process stereo frames delivered without copy: %s\n", zero_copy ? "yes" : "NO");
    std::printf("targets (latency <= 1.5x, throughput >= 0.7x, stereo >= 200 Hz, local >= 10 kHz): %s\n",
                pass ? "met" : "NOT met");
  }
  return 0;
}

}  // namespace
}  // namespace kestrel::launch

KESTREL_REGISTER_COMMAND("bench dds", "DDS latency/throughput through Kestrel vs raw ddsperf",
                         "kestrel bench dds [--duration S] [--domain N] [--json]\n"
                         "Run with CYCLONEDDS_URI=file://$PWD/config/cyclonedds/loopback.xml for loopback numbers.\n"
                         "Uses domains N..N+3 (N = --domain or $KESTREL_DOMAIN_ID or 42).",
                         kestrel::launch::run_bench_dds);
KESTREL_REGISTER_COMMAND("bench dds-peer", "(internal) peer process of `kestrel bench dds`",
                         "kestrel bench dds-peer --role pong|sink --duration S --domain N",
                         kestrel::launch::run_peer);
