// `kestrel launch FILE [--process NAME]` and `kestrel component list`.
#include <unistd.h>

#include <climits>
#include <cstdio>

#include "kestrel/common/cli.h"
#include "kestrel/common/log.h"
#include "kestrel/rt/component.h"
#include "kestrel/rt/process.h"
#include "launch_file.h"
#include "supervisor.h"

namespace kestrel::launch {
namespace {

std::string self_executable() {
  char buf[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) throw std::runtime_error("cannot resolve /proc/self/exe");
  buf[n] = '\0';
  return buf;
}

int run_in_process(const LaunchFile& file, const ProcessSpec& process) {
  rt::ContextOptions options;
  options.domain_id = file.domain_id;
  options.dds_config = file.dds_config;
  options.process_name = process.name;
  rt::Context context(options);
  rt::ComponentHost host(context, file.clock == "data" ? rt::Clock::Kind::kData : rt::Clock::Kind::kWall);
  for (const auto& spec : process.components) host.add(spec);
  host.activate_all();
  KLOG_INFO("launch", "process '" << process.name << "' running " << process.components.size()
                                  << " components on DDS domain " << context.domain_id());
  const int code = host.spin();
  host.shutdown_all();
  KLOG_INFO("launch", "process '" << process.name << "' stopped");
  return code;
}

int run_launch(const std::vector<std::string>& argv) {
  rt::block_termination_signals();
  cli::Args args(argv);
  if (args.positionals().size() != 1) throw cli::UsageError("expected exactly one launch file");
  const std::string only = args.get("process");
  args.reject_unknown();
  const LaunchFile file = load_launch_file(args.positionals()[0]);
  // An explicit environment domain wins over the file so tests can isolate runs.
  LaunchFile effective = file;
  if (std::getenv("KESTREL_DOMAIN_ID")) effective.domain_id = -1;
  if (!only.empty()) {
    for (const auto& p : effective.processes)
      if (p.name == only) return run_in_process(effective, p);
    throw cli::UsageError("launch file has no process named '" + only + "'");
  }
  if (effective.processes.size() == 1) return run_in_process(effective, effective.processes[0]);
  SupervisorOptions supervisor;
  supervisor.heartbeat_timeout_s = effective.heartbeat_timeout_s;
  return supervise(effective, self_executable(), supervisor);
}

int run_component_list(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json"});
  const bool json = args.flag("json");
  args.reject_unknown();
  const auto all = rt::ComponentRegistry::instance().all();
  if (json) {
    std::printf("{\"components\": [");
    for (size_t i = 0; i < all.size(); ++i)
      std::printf("%s{\"type\": \"%s\", \"summary\": \"%s\"}", i ? ", " : "", all[i]->type.c_str(),
                  all[i]->summary.c_str());
    std::printf("]}\n");
  } else {
    for (const auto* c : all) std::printf("%-22s %s\n", c->type.c_str(), c->summary.c_str());
  }
  return 0;
}

}  // namespace
}  // namespace kestrel::launch

KESTREL_REGISTER_COMMAND("launch", "run components from a launch file (one process or supervised children)",
                         "kestrel launch FILE.yaml [--process NAME]\n\n"
                         "One process in the file: all its components are composed in this process.\n"
                         "Several: each runs as a supervised child (restart per policy); SIGINT/SIGTERM stop all.\n"
                         "--process NAME runs only that process of the file (what the supervisor executes).\n"
                         "KESTREL_DOMAIN_ID overrides the file's domain_id.",
                         kestrel::launch::run_launch);
KESTREL_REGISTER_COMMAND("component list", "list registered component types", "kestrel component list [--json]",
                         kestrel::launch::run_component_list);
