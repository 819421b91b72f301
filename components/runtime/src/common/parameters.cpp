#include "kestrel/common/parameters.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "kestrel/common/error.h"

namespace kestrel {

Parameters::Parameters(YAML::Node node, std::string source, std::string scope)
    : node_(std::move(node)), source_(std::move(source)), scope_(std::move(scope)) {
  if (node_ && !node_.IsNull() && !node_.IsMap())
    throw InputError(source_, scope_.empty() ? "<root>" : scope_, "expected a map of parameters",
                     node_.Mark().line >= 0 ? node_.Mark().line + 1 : -1);
}

Parameters Parameters::from_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return from_string(ss.str(), path);
}

Parameters Parameters::from_string(const std::string& yaml, const std::string& source) {
  try {
    return Parameters(YAML::Load(yaml), source);
  } catch (const YAML::Exception& e) {
    throw InputError(source, "", "YAML syntax error: " + e.msg, e.mark.line >= 0 ? e.mark.line + 1 : -1);
  }
}

YAML::Node Parameters::lookup(const std::string& key) const {
  read_.insert(key);
  if (!node_ || !node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
  return node_[key];
}

bool Parameters::has(const std::string& key) const {
  if (!node_ || !node_.IsMap()) return false;
  return static_cast<bool>(node_[key]);
}

std::string Parameters::where(const std::string& key) const {
  // Copy-construct: assigning a missing-key (zombie) node to another Node throws in yaml-cpp.
  const YAML::Node n = (node_ && node_.IsMap()) ? node_[key] : YAML::Node(YAML::NodeType::Undefined);
  int line = -1;
  if (n && n.Mark().line >= 0) line = n.Mark().line + 1;
  else if (node_ && node_.Mark().line >= 0) line = node_.Mark().line + 1;
  return source_ + (line >= 0 ? ":" + std::to_string(line) : "");
}

void Parameters::fail(const std::string& key, const std::string& message) const {
  // Copy-construct: assigning a missing-key (zombie) node to another Node throws in yaml-cpp.
  const YAML::Node n = (node_ && node_.IsMap()) ? node_[key] : YAML::Node(YAML::NodeType::Undefined);
  int line = -1;
  if (n && n.Mark().line >= 0) line = n.Mark().line + 1;
  else if (node_ && node_.Mark().line >= 0) line = node_.Mark().line + 1;
  throw InputError(source_, scope_.empty() ? key : scope_ + "." + key, message, line);
}

double Parameters::get_double(const std::string& key, double fallback, double min, double max) const {
  YAML::Node n = lookup(key);
  if (!n) return fallback;
  double v = 0;
  try {
    if (!n.IsScalar()) fail(key, "expected a number");
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    fail(key, "expected a number, got '" + n.Scalar() + "'");
  }
  if (!std::isfinite(v)) fail(key, "must be finite");
  if (v < min || v > max) {
    std::ostringstream os;
    os << "value " << v << " out of range [" << min << ", " << max << "]";
    fail(key, os.str());
  }
  return v;
}

long Parameters::get_int(const std::string& key, long fallback, long min, long max) const {
  YAML::Node n = lookup(key);
  if (!n) return fallback;
  long v = 0;
  try {
    if (!n.IsScalar()) fail(key, "expected an integer");
    v = n.as<long>();
  } catch (const YAML::Exception&) {
    fail(key, "expected an integer, got '" + n.Scalar() + "'");
  }
  if (v < min || v > max) {
    fail(key, "value " + std::to_string(v) + " out of range [" + std::to_string(min) + ", " +
                  std::to_string(max) + "]");
  }
  return v;
}

bool Parameters::get_bool(const std::string& key, bool fallback) const {
  YAML::Node n = lookup(key);
  if (!n) return fallback;
  try {
    if (!n.IsScalar()) fail(key, "expected true or false");
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    fail(key, "expected true or false, got '" + n.Scalar() + "'");
  }
}

std::string Parameters::get_string(const std::string& key, const std::string& fallback) const {
  YAML::Node n = lookup(key);
  if (!n) return fallback;
  if (!n.IsScalar()) fail(key, "expected a string");
  return n.Scalar();
}

std::string Parameters::get_choice(const std::string& key, const std::string& fallback,
                                   const std::vector<std::string>& choices) const {
  const std::string v = get_string(key, fallback);
  for (const auto& c : choices)
    if (c == v) return v;
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : "|") + c;
  fail(key, "'" + v + "' is not one of " + list);
}

std::vector<double> Parameters::get_doubles(const std::string& key, const std::vector<double>& fallback,
                                            size_t expected_size) const {
  YAML::Node n = lookup(key);
  if (!n) return fallback;
  if (!n.IsSequence()) fail(key, "expected a list of numbers");
  std::vector<double> out;
  for (const auto& item : n) {
    try {
      out.push_back(item.as<double>());
    } catch (const YAML::Exception&) {
      fail(key, "expected a list of numbers, found '" + item.Scalar() + "'");
    }
    if (!std::isfinite(out.back())) fail(key, "all values must be finite");
  }
  if (expected_size && out.size() != expected_size)
    fail(key, "expected " + std::to_string(expected_size) + " numbers, got " + std::to_string(out.size()));
  return out;
}

std::vector<std::string> Parameters::get_strings(const std::string& key,
                                                 const std::vector<std::string>& fallback) const {
  YAML::Node n = lookup(key);
  if (!n) return fallback;
  if (!n.IsSequence()) fail(key, "expected a list of strings");
  std::vector<std::string> out;
  for (const auto& item : n) {
    if (!item.IsScalar()) fail(key, "expected a list of strings");
    out.push_back(item.Scalar());
  }
  return out;
}

Parameters Parameters::child(const std::string& key) const {
  YAML::Node n = lookup(key);
  if (n && !n.IsMap() && !n.IsNull()) fail(key, "expected a map");
  return Parameters(n ? n : YAML::Node(YAML::NodeType::Undefined), source_, scope_.empty() ? key : scope_ + "." + key);
}

void Parameters::reject_unknown() const {
  if (!node_ || !node_.IsMap()) return;
  for (const auto& kv : node_) {
    const std::string key = kv.first.Scalar();
    if (!read_.count(key)) {
      throw InputError(source_, scope_.empty() ? key : scope_ + "." + key, "unknown parameter",
                       kv.first.Mark().line >= 0 ? kv.first.Mark().line + 1 : -1);
    }
  }
}

}  // namespace kestrel
