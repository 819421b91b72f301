// `kestrel ground --demo`: the ground-station web page fed by a synthetic source.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <thread>

#include "kestrel/common/cli.h"
#include "kestrel/ground_station/demo_source.h"
#include "kestrel/ground_station/ground_server.h"
#ifdef KESTREL_GROUND_LIVE
#include "../live/ground_live.h"
#endif

#ifndef KESTREL_GROUND_WEB_ROOT
#define KESTREL_GROUND_WEB_ROOT ""
#endif

namespace {

std::atomic<int> g_signal{0};
void on_signal(int sig) { g_signal = sig; }

#ifdef KESTREL_GROUND_LIVE
int run_live_mode(const kestrel::ground::Options& opt, double duration, int domain) {
  kestrel::ground::GroundServer server(opt);
  server.start();
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::printf("kestrel ground: serving http://%s:%u/ (live DDS, web root %s)\n",
              opt.bind_address == "0.0.0.0" ? "127.0.0.1" : opt.bind_address.c_str(), server.port(),
              opt.web_root.c_str());
  std::fflush(stdout);
  kestrel::ground::run_live(server, g_signal, duration, domain);
  server.stop();
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  std::printf("kestrel ground: stopped (%zu goals received)\n", server.received_goals().size());
  return g_signal == SIGINT ? kestrel::cli::kInterrupted : kestrel::cli::kOk;
}
#endif

int run_ground(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"demo"});
  const bool demo = args.flag("demo");
  kestrel::ground::Options opt;
  const long port = args.get_int("port", 8080);
  if (port < 0 || port > 65535) throw kestrel::cli::UsageError("--port must be 0..65535");
  opt.port = static_cast<uint16_t>(port);
  opt.bind_address = args.get("bind", "0.0.0.0");
  opt.web_root = args.get("web-root", KESTREL_GROUND_WEB_ROOT);
  const double rate = args.get_double("rate", 20);
  const double duration = args.get_double("duration", 0);
  const double reset_after = args.get_double("reset-after", 0);
  const long seed = args.get_int("seed", 1);
  const long domain = args.get_int("domain", -1);
  args.reject_unknown();
  if (!(rate > 0 && rate <= 200)) throw kestrel::cli::UsageError("--rate must be in (0, 200] Hz");
#ifndef KESTREL_GROUND_LIVE
  if (!demo) throw kestrel::cli::UsageError("this build has no live DDS mode (needs the runtime); use --demo");
#endif
  if (!demo) return run_live_mode(opt, duration, static_cast<int>(domain));

  kestrel::ground::GroundServer server(opt);
  kestrel::ground::DemoOptions demo_opt;
  demo_opt.seed = static_cast<uint32_t>(seed);
  auto source = std::make_shared<kestrel::ground::DemoSource>(demo_opt);
  std::mutex source_mutex;
  server.set_goal_callback([&](double x, double y, double z) {
    std::printf("goal received: x=%.3f y=%.3f z=%.3f\n", x, y, z);
    std::fflush(stdout);
    std::lock_guard<std::mutex> lock(source_mutex);
    source->set_goal(x, y, z);
  });
  server.start();
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::printf("kestrel ground: serving http://%s:%u/ (demo, %zu world voxels, web root %s)\n",
              opt.bind_address == "0.0.0.0" ? "127.0.0.1" : opt.bind_address.c_str(), server.port(),
              source->world_voxels(), opt.web_root.c_str());
  std::fflush(stdout);

  const double dt = 1.0 / rate;
  const auto t0 = std::chrono::steady_clock::now();
  auto next = t0;
  double since_reset = 0;
  while (g_signal == 0) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (duration > 0 && elapsed >= duration) break;
    if (reset_after > 0 && since_reset >= reset_after) {
      // Simulate the data source restarting: new source, server state reset, browsers clear.
      std::lock_guard<std::mutex> lock(source_mutex);
      source = std::make_shared<kestrel::ground::DemoSource>(demo_opt);
      server.reset();
      since_reset = 0;
      std::printf("demo source restarted\n");
      std::fflush(stdout);
    }
    {
      std::lock_guard<std::mutex> lock(source_mutex);
      source->step(dt, server);
    }
    since_reset += dt;
    next += std::chrono::microseconds(static_cast<int64_t>(dt * 1e6));
    std::this_thread::sleep_until(next);
  }
  server.stop();
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  std::printf("kestrel ground: stopped (%zu goals received)\n", server.received_goals().size());
  return g_signal == SIGINT ? kestrel::cli::kInterrupted : kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "ground", "Ground-station web page (three.js): live DDS feed or a synthetic demo",
    "kestrel ground [--port 8080] [--bind 0.0.0.0] [--web-root DIR] [--duration S] [--domain N]\n"
    "kestrel ground --demo [--port 8080] [--bind 0.0.0.0] [--web-root DIR] [--rate 20] [--duration S]\n"
    "               [--reset-after S] [--seed N]\n"
    "  Without --demo: map (/map/snapshot + /map/delta), /odom, /planner/path(_raw), /planner/status and\n"
    "  /kestrel/stats from DDS; goals from the page are published on /goal_pose.\n"
    "  Serves the ground-station page on http://HOST:PORT/ and feeds it a synthetic growing map and a\n"
    "  vehicle flying planned paths. Goals sent from the page are printed (\"goal received: ...\") and\n"
    "  listed at /api/goals. --port 0 picks a free port (printed). --reset-after restarts the demo\n"
    "  source every S seconds (exercises the browsers' state reset). Stops on Ctrl-C / SIGTERM or\n"
    "  after --duration seconds.",
    run_ground);
