// Typed, validated component parameters read from a YAML map.
//
// Every accessor records the key it read; after configure() the runtime calls
// reject_unknown() so a typo in a config file is an error naming file:line and key,
// not a silently ignored setting. Wrong types and out-of-range values throw
// kestrel::InputError with the same location information.
#pragma once

#include <yaml-cpp/yaml.h>

#include <limits>
#include <set>
#include <string>
#include <vector>

namespace kestrel {

class Parameters {
 public:
  Parameters() = default;
  /// `node` must be a map (or null = empty). `source` names the file, `scope` the
  /// owner ("processes[0].components[1].parameters") for messages.
  Parameters(YAML::Node node, std::string source, std::string scope = "");

  /// Convenience: load a whole YAML file (throws InputError on syntax errors).
  static Parameters from_file(const std::string& path);
  static Parameters from_string(const std::string& yaml, const std::string& source = "<string>");

  bool has(const std::string& key) const;

  double get_double(const std::string& key, double fallback,
                    double min = -std::numeric_limits<double>::infinity(),
                    double max = std::numeric_limits<double>::infinity()) const;
  long get_int(const std::string& key, long fallback, long min = std::numeric_limits<long>::min(),
               long max = std::numeric_limits<long>::max()) const;
  bool get_bool(const std::string& key, bool fallback) const;
  std::string get_string(const std::string& key, const std::string& fallback) const;
  /// A string restricted to `choices`.
  std::string get_choice(const std::string& key, const std::string& fallback,
                         const std::vector<std::string>& choices) const;
  std::vector<double> get_doubles(const std::string& key, const std::vector<double>& fallback,
                                  size_t expected_size = 0) const;
  std::vector<std::string> get_strings(const std::string& key,
                                       const std::vector<std::string>& fallback) const;
  /// The raw YAML value of `key` (marks it as read; null node when absent), for structured
  /// values the caller validates itself (lists of maps).
  YAML::Node raw(const std::string& key) const { return lookup(key); }
  /// A nested map as its own Parameters (same file, extended scope).
  Parameters child(const std::string& key) const;

  /// Throws InputError for the first key present in the YAML that nothing read.
  void reject_unknown() const;

  const YAML::Node& node() const { return node_; }
  const std::string& source() const { return source_; }
  /// "file:line" of `key` (or of the map itself when the key is absent).
  std::string where(const std::string& key) const;
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;

 private:
  YAML::Node lookup(const std::string& key) const;
  YAML::Node node_;
  std::string source_;
  std::string scope_;
  mutable std::set<std::string> read_;
};

}  // namespace kestrel
