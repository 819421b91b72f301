#include "kestrel/common/cli.h"

#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "kestrel/common/error.h"

namespace kestrel::cli {

Args::Args(const std::vector<std::string>& argv, const std::vector<std::string>& flags) {
  auto is_flag = [&](const std::string& k) {
    for (const auto& f : flags)
      if (f == k) return true;
    return k == "help";
  };
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a.size() > 2 && a.compare(0, 2, "--") == 0) {
      std::string key = a.substr(2);
      std::string value;
      const auto eq = key.find('=');
      if (eq != std::string::npos) {
        value = key.substr(eq + 1);
        key = key.substr(0, eq);
      } else if (is_flag(key)) {
        value = "true";
      } else {
        if (i + 1 >= argv.size()) throw UsageError("option --" + key + " needs a value");
        value = argv[++i];
      }
      options_[key].push_back(value);
    } else {
      positionals_.push_back(a);
    }
  }
}

bool Args::has(const std::string& key) const {
  used_[key] = true;
  return options_.count(key) > 0;
}

std::string Args::get(const std::string& key, const std::string& fallback) const {
  used_[key] = true;
  auto it = options_.find(key);
  return it == options_.end() ? fallback : it->second.back();
}

std::string Args::require(const std::string& key) const {
  if (!has(key)) throw UsageError("missing required option --" + key);
  return get(key);
}

double Args::get_double(const std::string& key, double fallback) const {
  if (!has(key)) return fallback;
  const std::string v = get(key);
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0') throw UsageError("--" + key + ": '" + v + "' is not a number");
  return d;
}

long Args::get_int(const std::string& key, long fallback) const {
  if (!has(key)) return fallback;
  const std::string v = get(key);
  char* end = nullptr;
  const long n = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0') throw UsageError("--" + key + ": '" + v + "' is not an integer");
  return n;
}

std::vector<double> Args::get_doubles(const std::string& key, size_t expected) const {
  std::vector<double> out;
  if (!has(key)) return out;
  std::stringstream ss(get(key));
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double d = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0')
      throw UsageError("--" + key + ": '" + item + "' is not a number");
    out.push_back(d);
  }
  if (expected && out.size() != expected)
    throw UsageError("--" + key + " needs " + std::to_string(expected) + " comma-separated numbers, got " +
                     std::to_string(out.size()));
  return out;
}

void Args::reject_unknown() const {
  for (const auto& kv : options_)
    if (!used_.count(kv.first)) throw UsageError("unknown option --" + kv.first);
}

CommandRegistry& CommandRegistry::instance() {
  static CommandRegistry registry;
  return registry;
}

void CommandRegistry::add(Command command) {
  const std::string path = command.path;
  if (commands_.count(path)) {
    std::fprintf(stderr, "kestrel: command '%s' registered twice\n", path.c_str());
    std::abort();
  }
  commands_.emplace(path, std::move(command));
}

const Command* CommandRegistry::find(const std::vector<std::string>& argv, size_t* consumed) const {
  const Command* best = nullptr;
  std::string path;
  for (size_t i = 0; i < argv.size() && i < 4; ++i) {
    path += (i ? " " : "") + argv[i];
    auto it = commands_.find(path);
    if (it != commands_.end()) {
      best = &it->second;
      *consumed = i + 1;
    }
  }
  return best;
}

std::vector<const Command*> CommandRegistry::all() const {
  std::vector<const Command*> out;
  for (const auto& kv : commands_) out.push_back(&kv.second);
  return out;
}

CommandRegistrar::CommandRegistrar(const char* path, const char* summary, const char* usage, CommandFn fn) {
  CommandRegistry::instance().add(Command{path, summary, usage, std::move(fn)});
}

int run_guarded(const std::function<int()>& run) {
  try {
    return run();
  } catch (const UsageError& e) {
    std::fprintf(stderr, "kestrel: usage error: %s (try --help)\n", e.what());
    return kUsage;
  } catch (const InputError& e) {
    std::fprintf(stderr, "kestrel: error: %s\n", e.what());
    return kBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kestrel: error: %s\n", e.what());
    return kFailure;
  }
}

}  // namespace kestrel::cli
