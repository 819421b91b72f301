#include "launch_file.h"

#include <filesystem>
#include <set>

#include "kestrel/common/error.h"
#include "kestrel/rt/component.h"

namespace kestrel::launch {

namespace {

std::string resolve_relative(const std::string& path, const std::string& base_file) {
  if (path.empty() || path.front() == '/' || path.front() == '<') return path;
  const std::filesystem::path candidate = std::filesystem::path(base_file).parent_path() / path;
  // Non-throwing overload: a name the OS rejects (e.g. ENAMETOOLONG) is just "not found here",
  // not a filesystem_error escaping the loader (found by fuzz_launch_file).
  std::error_code ec;
  if (std::filesystem::exists(candidate, ec)) return candidate.string();
  return path;  // relative to the working directory (usually the repo root)
}

}  // namespace

LaunchFile load_launch_file(const std::string& path) {
  LaunchFile file;
  file.path = path;
  const Parameters root = Parameters::from_file(path);
  if (!root.node() || !root.node().IsMap()) throw InputError(path, "", "a launch file must be a YAML map");
  file.domain_id = static_cast<int>(root.get_int("domain_id", -1, -1, 232));
  file.dds_config = resolve_relative(root.get_string("dds_config", ""), path);
  file.clock = root.get_choice("clock", "wall", {"wall", "data"});
  root.get_string("description", "");
  file.heartbeat_timeout_s = root.get_double("heartbeat_timeout_s", file.heartbeat_timeout_s, 0.0, 3600.0);
  if (file.heartbeat_timeout_s > 0 && file.heartbeat_timeout_s < 2 * rt::kStatsPeriodS)
    root.fail("heartbeat_timeout_s", "must span at least two heartbeat periods (" +
                                         std::to_string(2 * rt::kStatsPeriodS) + " s), or be 0 to disable");
  if (!root.has("processes")) root.fail("processes", "missing: a launch file lists at least one process");
  const YAML::Node processes = root.raw("processes");
  if (!processes.IsSequence() || processes.size() == 0)
    root.fail("processes", "expected a non-empty list of processes");
  std::set<std::string> process_names, component_names;
  for (size_t i = 0; i < processes.size(); ++i) {
    const std::string scope = "processes[" + std::to_string(i) + "]";
    const Parameters p(processes[i], path, scope);
    ProcessSpec spec;
    spec.where = path + ":" + std::to_string(processes[i].Mark().line + 1);
    spec.name = p.get_string("name", "process" + std::to_string(i));
    if (!process_names.insert(spec.name).second) p.fail("name", "duplicate process name '" + spec.name + "'");
    spec.restart =
        p.get_choice("restart", "never", {"never", "on-failure"}) == "never" ? RestartPolicy::kNever
                                                                             : RestartPolicy::kOnFailure;
    spec.max_restarts = static_cast<int>(p.get_int("max_restarts", 5, 0, 1000));
    spec.restart_backoff_s = p.get_double("restart_backoff_s", 0.5, 0.0, 60.0);
    spec.required = p.get_bool("required", false);
    if (!p.has("components")) p.fail("components", "missing: each process composes at least one component");
    const YAML::Node comps = p.raw("components");
    if (!comps.IsSequence() || comps.size() == 0) p.fail("components", "expected a non-empty list");
    for (size_t j = 0; j < comps.size(); ++j) {
      const std::string cscope = scope + ".components[" + std::to_string(j) + "]";
      const Parameters c(comps[j], path, cscope);
      rt::ComponentSpec cs;
      cs.where = path + ":" + std::to_string(comps[j].Mark().line + 1);
      if (!c.has("type")) c.fail("type", "missing component type");
      cs.type = c.get_string("type", "");
      if (!rt::ComponentRegistry::instance().find(cs.type))
        c.fail("type", "unknown component type '" + cs.type + "' (see `kestrel component list`)");
      cs.name = c.get_string("name", cs.type);
      if (!component_names.insert(cs.name).second) c.fail("name", "duplicate component name '" + cs.name + "'");
      cs.parameters = c.child("parameters");
      const Parameters remap = c.child("remap");
      if (remap.node() && remap.node().IsMap()) {
        for (const auto& kv : remap.node()) {
          const std::string from = kv.first.Scalar();
          cs.remaps[from] = remap.get_string(from, "");
        }
      }
      c.reject_unknown();
      spec.components.push_back(std::move(cs));
    }
    p.reject_unknown();
    file.processes.push_back(std::move(spec));
  }
  root.reject_unknown();
  return file;
}

}  // namespace kestrel::launch
