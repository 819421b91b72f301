// Fuzz target: kestrel::mcap::McapReader on a temp file — indexed read (read_summary +
// read_messages, with and without a topic/time filter) and the never-throwing linear scan().
// Contract: the constructor / read_messages throw kestrel::InputError (or std::invalid_argument)
// for bad input; read_summary returns false; scan() never throws.
#include <cstdint>
#include <stdexcept>
#include <string>

#include "fuzz_common.h"
#include "kestrel/common/error.h"
#include "kestrel/recorder/mcap.h"

namespace {

volatile uint64_t g_sink = 0;

bool touch(const kestrel::mcap::MessageView& m) {
  // Read every byte the reader hands out, so ASan sees out-of-bounds views.
  uint64_t s = m.size + m.log_time_ns + m.sequence;
  for (size_t i = 0; i < m.size; ++i) s += m.data[i];
  if (m.channel) s += m.channel->topic.size();
  if (m.schema) s += m.schema->data.size();
  g_sink = g_sink + s;
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = kestrel::fuzz::scratch_dir() + "/input.mcap";
  kestrel::fuzz::write_file(path, data, size);
  try {
    kestrel::mcap::McapReader reader(path);
    std::string why;
    if (reader.read_summary(&why)) {
      try {
        reader.read_messages({}, touch);
      } catch (const kestrel::InputError&) {
      }
      try {
        kestrel::mcap::ReadFilter filter;
        filter.start_ns = 1;
        filter.end_ns = UINT64_MAX / 2;
        for (const auto& [id, ch] : reader.summary().channels) {
          filter.topics.insert(ch.topic);
          break;
        }
        reader.read_messages(filter, touch);
      } catch (const kestrel::InputError&) {
      }
    }
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  // scan() must not throw on damage; only the constructor may (not an MCAP file at all).
  try {
    kestrel::mcap::McapReader reader(path);
    const kestrel::mcap::ScanReport report = reader.scan(touch);
    g_sink = g_sink + report.messages + report.damage.size();
  } catch (const kestrel::InputError&) {
  }
  return 0;
}
