// `kestrel mcap info FILE [--json]` and `kestrel mcap check FILE [--json]`.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/recorder/mcap.h"

namespace {

using kestrel::mcap::McapReader;
using kestrel::mcap::ScanReport;
using nlohmann::json;

std::string one_file(const kestrel::cli::Args& args, const char* command) {
  if (args.positionals().size() != 1)
    throw kestrel::cli::UsageError(std::string("usage: kestrel mcap ") + command + " FILE [--json]");
  return args.positionals()[0];
}

json damage_json(const ScanReport& r) {
  json d = json::array();
  for (const auto& x : r.damage) d.push_back({{"offset", x.offset}, {"resume", x.resume}, {"what", x.what}});
  return d;
}

/// Everything `info` reports: the linear scan's actual contents plus what the summary claims.
json describe(McapReader& reader, const ScanReport& r) {
  std::string summary_problem;
  const bool has_summary = reader.read_summary(&summary_problem);
  json j;
  j["file"] = reader.path();
  j["size_bytes"] = r.file_size;
  j["profile"] = r.profile;
  j["library"] = r.library;
  j["summary"] = has_summary ? json("ok") : json(summary_problem);
  j["messages"] = r.messages;
  j["orphan_messages"] = r.orphan_messages;
  j["start_time_ns"] = r.message_start_time;
  j["end_time_ns"] = r.message_end_time;
  j["duration_s"] = r.messages ? (r.message_end_time - r.message_start_time) * 1e-9 : 0.0;
  j["chunks"] = {{"ok", r.chunks_ok}, {"bad", r.chunks_bad}, {"crcs_checked", r.chunk_crcs_checked}};
  j["compression"] = json::array();
  for (const auto& c : r.compressions) j["compression"].push_back(c.empty() ? "none" : c);
  j["data_crc"] = !r.data_end_seen      ? json("not reached (no DataEnd)")
                  : r.data_crc_checked ? json(r.data_crc_ok ? "ok" : "mismatch")
                                       : json("absent");
  j["summary_crc"] = !r.footer_ok             ? json("not reached (no Footer)")
                     : r.summary_crc_checked ? json(r.summary_crc_ok ? "ok" : "mismatch")
                                             : json("absent");
  j["truncated"] = r.truncated;
  j["damage"] = damage_json(r);
  j["schemas"] = json::array();
  for (const auto& [id, s] : reader.scanned_schemas())
    j["schemas"].push_back({{"id", id}, {"name", s.name}, {"encoding", s.encoding}, {"bytes", s.data.size()}});
  j["channels"] = json::array();
  for (const auto& [id, c] : reader.scanned_channels()) {
    auto count = r.channel_message_counts.find(id);
    json ch = {{"id", id},
               {"topic", c.topic},
               {"message_encoding", c.message_encoding},
               {"schema_id", c.schema_id},
               {"messages", count == r.channel_message_counts.end() ? 0 : count->second}};
    auto s = reader.scanned_schemas().find(c.schema_id);
    ch["schema"] = s == reader.scanned_schemas().end() ? "" : s->second.name;
    ch["metadata_keys"] = json::array();
    for (const auto& [k, v] : c.metadata) ch["metadata_keys"].push_back(k);
    j["channels"].push_back(ch);
  }
  if (has_summary && reader.summary().statistics) {
    const auto& st = *reader.summary().statistics;
    j["statistics"] = {{"message_count", st.message_count}, {"chunk_count", st.chunk_count},
                       {"channel_count", st.channel_count}, {"schema_count", st.schema_count},
                       {"metadata_count", st.metadata_count}, {"attachment_count", st.attachment_count},
                       {"start_time_ns", st.message_start_time}, {"end_time_ns", st.message_end_time}};
  }
  j["chunk_indexes"] = has_summary ? reader.summary().chunk_indexes.size() : 0;
  return j;
}

void print_text(const json& j) {
  std::printf("file:        %s (%llu bytes)\n", j["file"].get<std::string>().c_str(),
              static_cast<unsigned long long>(j["size_bytes"].get<uint64_t>()));
  std::printf("profile:     \"%s\"   library: \"%s\"\n", j["profile"].get<std::string>().c_str(),
              j["library"].get<std::string>().c_str());
  std::printf("summary:     %s\n", j["summary"].get<std::string>().c_str());
  std::printf("messages:    %llu   time %.9f .. %.9f s (%.3f s)\n",
              static_cast<unsigned long long>(j["messages"].get<uint64_t>()),
              j["start_time_ns"].get<uint64_t>() * 1e-9, j["end_time_ns"].get<uint64_t>() * 1e-9,
              j["duration_s"].get<double>());
  std::string comp;
  for (const auto& c : j["compression"]) comp += (comp.empty() ? "" : ",") + c.get<std::string>();
  std::printf("chunks:      %llu ok, %llu bad, compression: %s\n",
              static_cast<unsigned long long>(j["chunks"]["ok"].get<uint64_t>()),
              static_cast<unsigned long long>(j["chunks"]["bad"].get<uint64_t>()), comp.empty() ? "-" : comp.c_str());
  std::printf("CRCs:        data %s, summary %s, chunks checked %llu\n", j["data_crc"].get<std::string>().c_str(),
              j["summary_crc"].get<std::string>().c_str(),
              static_cast<unsigned long long>(j["chunks"]["crcs_checked"].get<uint64_t>()));
  std::printf("schemas:     %zu\n", j["schemas"].size());
  for (const auto& s : j["schemas"])
    std::printf("  %3d %-40s %-8s %zu bytes\n", s["id"].get<int>(), s["name"].get<std::string>().c_str(),
                s["encoding"].get<std::string>().c_str(), s["bytes"].get<size_t>());
  std::printf("channels:    %zu\n", j["channels"].size());
  for (const auto& c : j["channels"])
    std::printf("  %3d %-36s %8llu msgs  %s [%s]\n", c["id"].get<int>(), c["topic"].get<std::string>().c_str(),
                static_cast<unsigned long long>(c["messages"].get<uint64_t>()), c["schema"].get<std::string>().c_str(),
                c["message_encoding"].get<std::string>().c_str());
  if (j["damage"].empty()) {
    std::printf("damage:      none\n");
  } else {
    std::printf("damage:      %zu region(s)%s\n", j["damage"].size(), j["truncated"].get<bool>() ? " (truncated)" : "");
    for (const auto& d : j["damage"])
      std::printf("  at byte %llu (intact again at %llu): %s\n",
                  static_cast<unsigned long long>(d["offset"].get<uint64_t>()),
                  static_cast<unsigned long long>(d["resume"].get<uint64_t>()), d["what"].get<std::string>().c_str());
  }
}

int run_info(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string path = one_file(args, "info");
  const bool as_json = args.flag("json");
  args.reject_unknown();
  McapReader reader(path);
  const ScanReport r = reader.scan();
  const json j = describe(reader, r);
  if (as_json)
    std::cout << j.dump(2) << "\n";
  else
    print_text(j);
  return kestrel::cli::kOk;
}

/// Full verification: every CRC, then the summary's claims against what the data holds.
int run_check(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string path = one_file(args, "check");
  const bool as_json = args.flag("json");
  args.reject_unknown();
  McapReader reader(path);
  const ScanReport r = reader.scan();
  std::vector<std::string> problems;
  for (const auto& d : r.damage) problems.push_back("byte " + std::to_string(d.offset) + ": " + d.what);
  if (!r.header_ok) problems.push_back("no valid Header record");
  if (r.orphan_messages) problems.push_back(std::to_string(r.orphan_messages) + " messages on unknown channels");
  std::string why;
  if (reader.read_summary(&why)) {
    const auto& sum = reader.summary();
    if (sum.statistics) {
      const auto& st = *sum.statistics;
      if (st.message_count != r.messages)
        problems.push_back("Statistics.message_count " + std::to_string(st.message_count) + " but data holds " +
                           std::to_string(r.messages));
      if (st.chunk_count != r.chunks_ok + r.chunks_bad)
        problems.push_back("Statistics.chunk_count " + std::to_string(st.chunk_count) + " but data holds " +
                           std::to_string(r.chunks_ok + r.chunks_bad));
      for (const auto& [id, n] : st.channel_message_counts) {
        auto it = r.channel_message_counts.find(id);
        const uint64_t actual = it == r.channel_message_counts.end() ? 0 : it->second;
        if (actual != n)
          problems.push_back("channel " + std::to_string(id) + ": Statistics says " + std::to_string(n) +
                             " messages, data holds " + std::to_string(actual));
      }
    }
    try {  // The indexed path must reach exactly the same messages.
      uint64_t indexed = 0;
      reader.read_messages({}, [&](const kestrel::mcap::MessageView&) { return ++indexed, true; });
      if (indexed != r.messages)
        problems.push_back("indexed read found " + std::to_string(indexed) + " messages, linear scan " +
                           std::to_string(r.messages));
    } catch (const kestrel::InputError& e) {
      problems.push_back(std::string("indexed read: ") + e.what());
    }
  } else if (r.damage.empty()) {
    std::fprintf(stderr, "note: %s\n", why.c_str());
  }
  if (as_json) {
    std::cout << json{{"file", path}, {"ok", problems.empty()}, {"messages", r.messages},
                      {"chunks_ok", r.chunks_ok}, {"chunks_bad", r.chunks_bad},
                      {"chunk_crcs_checked", r.chunk_crcs_checked},
                      {"data_crc", r.data_crc_checked ? json(r.data_crc_ok) : json(nullptr)},
                      {"summary_crc", r.summary_crc_checked ? json(r.summary_crc_ok) : json(nullptr)},
                      {"problems", problems}, {"damage", damage_json(r)}}
                     .dump(2)
              << "\n";
  } else {
    for (const auto& p : problems) std::printf("FAIL %s\n", p.c_str());
    std::printf("%s: %s (%llu messages, %llu chunks, %llu chunk CRCs, data CRC %s, summary CRC %s)\n", path.c_str(),
                problems.empty() ? "OK" : "DAMAGED", static_cast<unsigned long long>(r.messages),
                static_cast<unsigned long long>(r.chunks_ok + r.chunks_bad),
                static_cast<unsigned long long>(r.chunk_crcs_checked),
                r.data_crc_checked ? (r.data_crc_ok ? "ok" : "bad") : "absent",
                r.summary_crc_checked ? (r.summary_crc_ok ? "ok" : "bad") : "absent");
  }
  return problems.empty() ? kestrel::cli::kOk : kestrel::cli::kFailure;
}

}  // namespace

KESTREL_REGISTER_COMMAND("mcap info", "Channels, schemas, counts, time range, chunks and damage of an MCAP file",
                         "kestrel mcap info FILE [--json]\n"
                         "  Scans the whole file (checking every CRC) and reports profile, schemas, channels with\n"
                         "  message counts, time range, chunk count, compression, CRC status and any damage\n"
                         "  (byte offset where it starts and where intact data resumes).",
                         run_info);
KESTREL_REGISTER_COMMAND("mcap check", "Verify an MCAP file: CRCs, structure, summary vs. data",
                         "kestrel mcap check FILE [--json]\n"
                         "  Exit 0 when intact and consistent, 1 when damaged or inconsistent, 3 when not MCAP.",
                         run_check);
