// `kestrel security init DIR`: key store and per-role Cyclone configs for DDS-Security.
#include <cstdio>
#include <iostream>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/security/keystore.h"

namespace {

namespace sec = kestrel::security;

sec::DomainRange parse_domains(const std::string& text) {
  sec::DomainRange r;
  const size_t dash = text.find('-');
  try {
    size_t used = 0;
    if (dash == std::string::npos) {
      r.min = r.max = std::stoi(text, &used);
      if (used != text.size()) throw std::invalid_argument(text);
    } else {
      r.min = std::stoi(text.substr(0, dash), &used);
      if (used != dash) throw std::invalid_argument(text);
      const std::string hi = text.substr(dash + 1);
      r.max = std::stoi(hi, &used);
      if (used != hi.size()) throw std::invalid_argument(text);
    }
  } catch (const std::logic_error&) {
    throw kestrel::cli::UsageError("--domains '" + text + "' is not N or MIN-MAX");
  }
  return r;
}

int run_security_init(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"force", "json"});
  if (args.positionals().size() != 1) throw kestrel::cli::UsageError("expected one directory: kestrel security init DIR");
  sec::KeystoreOptions o;
  try {
    if (args.has("roles")) o.roles = sec::select_roles(args.get("roles"));
    o.protection = sec::parse_protection(args.get("protection", "encrypt"));
  } catch (const std::invalid_argument& e) {
    throw kestrel::cli::UsageError(e.what());
  }
  o.domains = parse_domains(args.get("domains", "0-230"));
  o.validity_days = static_cast<int>(args.get_int("days", 365));
  o.overwrite = args.flag("force");
  o.base_config_path = args.get("base", sec::base_config_from_environment());
  if (o.base_config_path.empty())
    throw kestrel::cli::UsageError("no base Cyclone config: pass --base FILE (e.g. config/cyclonedds/flight.xml) "
                                   "or set CYCLONEDDS_URI=file://...");
  const bool json = args.flag("json");
  args.reject_unknown();

  const auto result = sec::create_keystore(args.positionals()[0], o);
  if (json) {
    nlohmann::json j;
    j["directory"] = result.directory;
    j["protection"] = sec::protection_name(o.protection);
    j["domains"] = {o.domains.min, o.domains.max};
    j["roles"] = nlohmann::json::object();
    for (size_t i = 0; i < o.roles.size(); ++i) j["roles"][o.roles[i].name] = result.role_configs[i];
    std::cout << j.dump() << "\n";
  } else {
    std::cout << "key store in " << result.directory << " (protection " << sec::protection_name(o.protection)
              << ", domains " << o.domains.min << "-" << o.domains.max << ")\n";
    for (size_t i = 0; i < o.roles.size(); ++i)
      std::cout << "  " << o.roles[i].name << ": CYCLONEDDS_URI=file://" << result.role_configs[i] << "\n";
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("security init", "create a DDS-Security key store: CA, role identities, signed policies",
                         "kestrel security init DIR [--roles onboard,ground-viewer,ground-operator]\n"
                         "                      [--base CYCLONE.xml] [--domains 0-230] [--protection encrypt|sign|none]\n"
                         "                      [--days 365] [--force] [--json]\n"
                         "Writes DIR/<role>.xml, one Cyclone DDS config per role (the base config, default the file\n"
                         "in $CYCLONEDDS_URI, plus a <Security> section). Use it as CYCLONEDDS_URI=file://DIR/<role>.xml,\n"
                         "a launch file's `dds_config:`, or --dds-config. Needs the `openssl` command.\n"
                         "Roles: onboard (read/write all), ground-viewer (read all, write nothing),\n"
                         "ground-operator (read all, write rt/goal_pose).\n",
                         run_security_init);
