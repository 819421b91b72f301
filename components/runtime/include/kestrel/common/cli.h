// Command registry and argument parsing for the single `kestrel` CLI.
//
// Each feature area registers its subcommands from its own folder with
// KESTREL_REGISTER_COMMAND, in a kestrel_plugin() OBJECT library, so the CLI grows
// without a central list. A command path is one or more words ("stereo disparity").
//
// Exit codes (documented in docs/cli.md) are the ExitCode values below.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace kestrel::cli {

enum ExitCode : int {
  kOk = 0,
  kFailure = 1,       ///< The work ran but failed (e.g. an acceptance criterion not met).
  kUsage = 2,         ///< Bad command line.
  kBadInput = 3,      ///< An input file/config is missing, malformed or inconsistent.
  kRuntimeError = 4,  ///< Middleware or system error (DDS, sockets, child processes).
  kInterrupted = 130  ///< Stopped by SIGINT.
};

/// Parsed command line: `--key value`, `--key=value`, boolean `--flag`, positionals.
class Args {
 public:
  /// `flags` lists the options that take no value (e.g. {"json", "help"}).
  Args(const std::vector<std::string>& argv, const std::vector<std::string>& flags = {});

  bool has(const std::string& key) const;
  bool flag(const std::string& key) const { return has(key); }
  std::string get(const std::string& key, const std::string& fallback = "") const;
  /// Throws UsageError when the option is absent.
  std::string require(const std::string& key) const;
  double get_double(const std::string& key, double fallback) const;
  long get_int(const std::string& key, long fallback) const;
  /// Comma-separated numbers, e.g. "1,2,0.5". Throws UsageError when the count differs
  /// from `expected` (unless expected == 0).
  std::vector<double> get_doubles(const std::string& key, size_t expected = 0) const;
  const std::vector<std::string>& positionals() const { return positionals_; }
  /// Options seen on the command line that the caller never asked for; commands call
  /// reject_unknown() after reading everything so typos are not silently ignored.
  void reject_unknown() const;

 private:
  std::map<std::string, std::vector<std::string>> options_;
  std::vector<std::string> positionals_;
  mutable std::map<std::string, bool> used_;
};

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// argv passed to a command excludes the program name and the command words.
using CommandFn = std::function<int(const std::vector<std::string>& argv)>;

struct Command {
  std::string path;     ///< "stereo disparity"
  std::string summary;  ///< One line for `kestrel --help`.
  std::string usage;    ///< Full help text printed by `kestrel <path> --help`.
  CommandFn run;
};

class CommandRegistry {
 public:
  static CommandRegistry& instance();
  void add(Command command);
  /// Longest command path matching the leading words of argv; sets `consumed`.
  const Command* find(const std::vector<std::string>& argv, size_t* consumed) const;
  std::vector<const Command*> all() const;

 private:
  std::map<std::string, Command> commands_;
};

struct CommandRegistrar {
  CommandRegistrar(const char* path, const char* summary, const char* usage, CommandFn fn);
};

/// Runs `run`, turning UsageError into kUsage, kestrel::InputError into kBadInput and
/// other exceptions into kFailure, each with one clear line on stderr.
int run_guarded(const std::function<int()>& run);

}  // namespace kestrel::cli

#define KESTREL_CLI_CONCAT_INNER(a, b) a##b
#define KESTREL_CLI_CONCAT(a, b) KESTREL_CLI_CONCAT_INNER(a, b)
/// Registers a subcommand; `fn` is `int(const std::vector<std::string>&)`.
#define KESTREL_REGISTER_COMMAND(path, summary, usage, fn)                           \
  static ::kestrel::cli::CommandRegistrar KESTREL_CLI_CONCAT(kestrel_cmd_, __LINE__)( \
      path, summary, usage, fn)
