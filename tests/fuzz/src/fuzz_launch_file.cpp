// Fuzz target: the launch/composition file loader of the launcher (launcher/src/launch_file.cpp,
// compiled into this target because the launcher is an executable, not a library).
// The input is a whole launch file, written to a temp file so relative dds_config paths resolve
// against a real directory, as they do for `kestrel launch FILE`.
// Contract: bad input throws kestrel::InputError (or std::invalid_argument); anything else that
// escapes (std::filesystem::filesystem_error, YAML::Exception, ...) or a crash is a finding.
// A file that loads must satisfy what the supervisor relies on (checked with abort()).
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>

#include "fuzz_common.h"
#include "kestrel/common/error.h"
#include "kestrel/rt/component.h"
#include "launch_file.h"

namespace {

// The loader only asks the registry whether a type exists; the component code is never run, so
// the harness registers the type names the repository's launch files use (config/*.yaml) instead
// of linking every component. The factory is never called by load_launch_file.
struct RegisterTypes {
  RegisterTypes() {
    for (const char* type : {"demo_source", "demo_relay", "demo_sink", "sim_camera", "stereo_depth",
                             "stereo_odometry", "octomap_mapper", "dstar_planner", "vehicle_sim",
                             "dataset_player", "graph_slam", "recorder"}) {
      if (kestrel::rt::ComponentRegistry::instance().find(type)) continue;
      kestrel::rt::ComponentRegistry::instance().add(
          {type, "fuzz harness placeholder", []() -> std::unique_ptr<kestrel::rt::Component> { std::abort(); }});
    }
  }
};
const RegisterTypes kRegisterTypes;

void check_invariants(const kestrel::launch::LaunchFile& f) {
  if (f.processes.empty()) std::abort();
  if (f.domain_id < -1 || f.domain_id > 232) std::abort();
  if (!(f.heartbeat_timeout_s >= 0.0 && f.heartbeat_timeout_s <= 3600.0)) std::abort();
  std::set<std::string> processes, components;
  for (const auto& p : f.processes) {
    if (!processes.insert(p.name).second) std::abort();
    if (p.components.empty() || p.max_restarts < 0 || !(p.restart_backoff_s >= 0.0)) std::abort();
    for (const auto& c : p.components) {
      if (!kestrel::rt::ComponentRegistry::instance().find(c.type)) std::abort();
      if (!components.insert(c.name).second) std::abort();
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = kestrel::fuzz::scratch_dir() + "/launch.yaml";
  kestrel::fuzz::write_file(path, data, size);
  try {
    check_invariants(kestrel::launch::load_launch_file(path));
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
