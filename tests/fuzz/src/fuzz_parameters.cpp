// Fuzz target: YAML parameters (kestrel::Parameters) — from_string, every typed getter on the
// keys the document actually has, child scopes, and reject_unknown.
// Contract: bad input throws kestrel::InputError (or std::invalid_argument); nothing else escapes.
#include <cstdint>
#include <stdexcept>
#include <string>

#include "kestrel/common/error.h"
#include "kestrel/common/parameters.h"

namespace {

void exercise(const kestrel::Parameters& p, int depth) {
  const YAML::Node& node = p.node();
  if (!node.IsMap()) return;
  for (const auto& kv : node) {
    std::string key;
    try {
      key = kv.first.as<std::string>();
    } catch (const YAML::Exception&) {
      continue;  // non-scalar key: Parameters cannot address it, reject_unknown must report it
    }
    // Each getter separately: a type mismatch on one must not hide a crash in another.
    try { (void)p.has(key); } catch (const kestrel::InputError&) {}
    try { (void)p.get_double(key, 0.0, -1e6, 1e6); } catch (const kestrel::InputError&) {}
    try { (void)p.get_int(key, 0, -1000, 1000); } catch (const kestrel::InputError&) {}
    try { (void)p.get_int(key, 0); } catch (const kestrel::InputError&) {}
    try { (void)p.get_bool(key, false); } catch (const kestrel::InputError&) {}
    try { (void)p.get_string(key, ""); } catch (const kestrel::InputError&) {}
    try { (void)p.get_choice(key, "a", {"a", "b", "sgm"}); } catch (const kestrel::InputError&) {}
    try { (void)p.get_doubles(key, {}); } catch (const kestrel::InputError&) {}
    try { (void)p.get_doubles(key, {}, 3); } catch (const kestrel::InputError&) {}
    try { (void)p.get_strings(key, {}); } catch (const kestrel::InputError&) {}
    try { (void)p.where(key); } catch (const kestrel::InputError&) {}
    if (depth < 4) {
      try {
        exercise(p.child(key), depth + 1);
      } catch (const kestrel::InputError&) {
      }
    }
  }
  // Dotted lookups and a missing key.
  try { (void)p.get_double("a.b.c", 1.0); } catch (const kestrel::InputError&) {}
  try { (void)p.get_string("no_such_key", "x"); } catch (const kestrel::InputError&) {}
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const kestrel::Parameters p = kestrel::Parameters::from_string(text, "<fuzz>");
    exercise(p, 0);
    try {
      p.reject_unknown();  // everything was read above, except non-string keys
    } catch (const kestrel::InputError&) {
    }
    // A fresh object with nothing read: reject_unknown reports the first key.
    const kestrel::Parameters q = kestrel::Parameters::from_string(text, "<fuzz>");
    q.reject_unknown();
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
