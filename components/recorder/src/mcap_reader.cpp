// McapReader: summary-indexed reads and a damage-tolerant linear scan.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <queue>

#include "kestrel/common/error.h"
#include "mcap_codec.h"

namespace kestrel::mcap {

using detail::ChunkHeader;
using detail::Decoder;
using detail::ParseError;

namespace {
constexpr uint64_t kRecordHeader = 9;              // opcode u8 + length u64
constexpr uint64_t kFooterRecord = kRecordHeader + 20;
constexpr uint64_t kChunkFixed = 8 + 8 + 8 + 4 + 4;  // before the compression string

std::string hex32(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08" PRIX32, v);
  return buf;
}

bool topic_wanted(const ReadFilter& f, const Channel* c) {
  return f.topics.empty() || (c && f.topics.count(c->topic));
}
bool time_wanted(const ReadFilter& f, uint64_t t) { return t >= f.start_ns && t < f.end_ns; }

/// Parses the records inside a decompressed chunk; calls `on_message` for each Message and
/// `on_definition` for Schema/Channel records. Throws ParseError on malformed content.
template <typename OnMessage, typename OnSchema, typename OnChannel>
void parse_chunk_records(const std::vector<uint8_t>& records, OnMessage on_message, OnSchema on_schema,
                         OnChannel on_channel) {
  size_t pos = 0;
  while (pos < records.size()) {
    if (records.size() - pos < kRecordHeader)
      throw ParseError("chunk records end inside a record header at chunk offset " + std::to_string(pos));
    const uint8_t op = records[pos];
    const uint64_t len = detail::load_u64(&records[pos + 1]);
    if (len > records.size() - pos - kRecordHeader)
      throw ParseError(opcode_name(op) + " record at chunk offset " + std::to_string(pos) +
                       " runs past the chunk end");
    const uint8_t* content = &records[pos + kRecordHeader];
    switch (static_cast<Opcode>(op)) {
      case Opcode::kMessage: on_message(detail::decode_message(content, len), pos); break;
      case Opcode::kSchema: on_schema(detail::decode_schema(content, len)); break;
      case Opcode::kChannel: on_channel(detail::decode_channel(content, len)); break;
      default:
        if (op < 0x80) throw ParseError("unexpected " + opcode_name(op) + " record inside a chunk");
    }
    pos += kRecordHeader + len;
  }
}
}  // namespace

McapReader::McapReader(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw InputError(path, "file", std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(path, "file", "not a regular file");
  }
  size_ = static_cast<uint64_t>(st.st_size);
  uint8_t magic[8];
  if (size_ < 8 || !read_at(0, magic, 8) || std::memcmp(magic, kMagic, 8) != 0) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(path, "magic", "not an MCAP file (missing leading magic 0x89 'MCAP0' \\r\\n)");
  }
}

McapReader::~McapReader() {
  if (fd_ >= 0) ::close(fd_);
}

bool McapReader::read_at(uint64_t offset, void* out, size_t size) const {
  if (offset > size_ || size > size_ - offset) return false;
  auto* p = static_cast<uint8_t*>(out);
  while (size > 0) {
    const ssize_t n = ::pread(fd_, p, size, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n;
    offset += static_cast<uint64_t>(n);
    size -= static_cast<size_t>(n);
  }
  return true;
}

bool McapReader::read_summary(std::string* why) {
  auto fail = [&](const std::string& reason) {
    if (why) *why = reason;
    summary_ok_ = false;
    return false;
  };
  summary_ = Summary{};
  // Header (first record).
  uint8_t rh[kRecordHeader];
  if (!read_at(8, rh, sizeof rh) || rh[0] != static_cast<uint8_t>(Opcode::kHeader))
    return fail("no Header record after the magic");
  const uint64_t header_len = detail::load_u64(rh + 1);
  std::vector<uint8_t> buf(std::min<uint64_t>(header_len, 1 << 20));
  if (header_len > buf.size() || !read_at(8 + kRecordHeader, buf.data(), buf.size()))
    return fail("Header record truncated");
  try {
    Decoder d(buf.data(), buf.size(), "Header");
    summary_.profile = d.str("profile");
    summary_.library = d.str("library");
  } catch (const ParseError& e) {
    return fail(e.what());
  }
  // Footer + trailing magic.
  if (size_ < 8 + kFooterRecord + 8) return fail("file too short for a footer");
  const uint64_t footer_pos = size_ - 8 - kFooterRecord;
  uint8_t tail[kFooterRecord + 8];
  if (!read_at(footer_pos, tail, sizeof tail)) return fail("cannot read the footer");
  if (std::memcmp(tail + kFooterRecord, kMagic, 8) != 0)
    return fail("trailing magic missing (file truncated or still being written)");
  if (tail[0] != static_cast<uint8_t>(Opcode::kFooter) || detail::load_u64(tail + 1) != 20)
    return fail("no Footer record before the trailing magic");
  const uint64_t summary_start = detail::load_u64(tail + 9);
  const uint64_t summary_offset_start = detail::load_u64(tail + 17);
  const uint32_t summary_crc = static_cast<uint32_t>(detail::load_u64(tail + 25) & 0xFFFFFFFFu);
  if (summary_start == 0) return fail("file has no summary section (unindexed)");
  if (summary_start > footer_pos || (summary_offset_start != 0 && (summary_offset_start < summary_start ||
                                                                    summary_offset_start > footer_pos)))
    return fail("footer summary offsets point outside the file");
  std::vector<uint8_t> summary(footer_pos + kRecordHeader + 16 - summary_start);
  if (!read_at(summary_start, summary.data(), summary.size())) return fail("cannot read the summary");
  if (summary_crc != 0) {
    const uint32_t computed = crc32(summary.data(), summary.size());
    if (computed != summary_crc)
      return fail("summary CRC mismatch (stored " + hex32(summary_crc) + ", computed " + hex32(computed) + ")");
  }
  const uint64_t records_end = (summary_offset_start ? summary_offset_start : footer_pos) - summary_start;
  try {
    uint64_t pos = 0;
    while (pos < records_end) {
      if (records_end - pos < kRecordHeader) throw ParseError("summary ends inside a record header");
      const uint8_t op = summary[pos];
      const uint64_t len = detail::load_u64(&summary[pos + 1]);
      if (len > records_end - pos - kRecordHeader) throw ParseError("summary record runs past its section");
      const uint8_t* c = &summary[pos + kRecordHeader];
      switch (static_cast<Opcode>(op)) {
        case Opcode::kSchema: {
          Schema s = detail::decode_schema(c, len);
          summary_.schemas[s.id] = std::move(s);
          break;
        }
        case Opcode::kChannel: {
          Channel ch = detail::decode_channel(c, len);
          summary_.channels[ch.id] = std::move(ch);
          break;
        }
        case Opcode::kChunkIndex: summary_.chunk_indexes.push_back(detail::decode_chunk_index(c, len)); break;
        case Opcode::kStatistics: summary_.statistics = detail::decode_statistics(c, len); break;
        case Opcode::kMetadataIndex: ++summary_.metadata_count; break;
        case Opcode::kAttachmentIndex: ++summary_.attachment_count; break;
        default: break;
      }
      pos += kRecordHeader + len;
    }
  } catch (const ParseError& e) {
    return fail(std::string("summary: ") + e.what());
  }
  for (const auto& ci : summary_.chunk_indexes)
    if (ci.chunk_start_offset < 8 || ci.chunk_start_offset > summary_start ||
        ci.chunk_length > summary_start - ci.chunk_start_offset)
      return fail("chunk index points outside the data section (offset " +
                  std::to_string(ci.chunk_start_offset) + ")");
  summary_ok_ = true;
  return true;
}

void McapReader::read_messages(const ReadFilter& filter, const MessageCallback& callback) {
  if (!summary_ok_) throw InputError(path_, "summary", "read_messages() needs an intact summary; use scan()");
  std::set<uint16_t> channel_ids;
  for (const auto& [id, c] : summary_.channels)
    if (topic_wanted(filter, &c)) channel_ids.insert(id);
  if (summary_.chunk_indexes.empty()) {
    // Unchunked file: messages live directly in the data section.
    scan(callback, filter);
    return;
  }
  std::vector<const ChunkIndex*> chunks;
  for (const auto& ci : summary_.chunk_indexes) {
    if (ci.message_end_time < filter.start_ns || ci.message_start_time >= filter.end_ns) continue;
    bool has_channel = ci.message_index_offsets.empty();
    for (const auto& [id, off] : ci.message_index_offsets) has_channel |= channel_ids.count(id) > 0;
    if (has_channel) chunks.push_back(&ci);
  }
  std::stable_sort(chunks.begin(), chunks.end(), [](const ChunkIndex* a, const ChunkIndex* b) {
    return a->message_start_time < b->message_start_time;
  });

  struct Pending {
    uint64_t log_time;
    uint64_t order;  // file order tie-break
    std::shared_ptr<const std::vector<uint8_t>> buffer;
    size_t record_pos;
    uint64_t chunk_offset;
    bool operator>(const Pending& o) const { return std::tie(log_time, order) > std::tie(o.log_time, o.order); }
  };
  std::priority_queue<Pending, std::vector<Pending>, std::greater<Pending>> queue;
  uint64_t order = 0;
  bool stop = false;
  auto emit = [&](const Pending& p) {
    const auto& rec = *p.buffer;
    const uint64_t len = detail::load_u64(&rec[p.record_pos + 1]);
    const auto m = detail::decode_message(&rec[p.record_pos + kRecordHeader], len);
    MessageView v;
    v.channel = &summary_.channels.at(m.channel_id);
    auto s = summary_.schemas.find(v.channel->schema_id);
    v.schema = s == summary_.schemas.end() ? nullptr : &s->second;
    v.sequence = m.sequence;
    v.log_time_ns = m.log_time;
    v.publish_time_ns = m.publish_time;
    v.data = m.data;
    v.size = m.size;
    v.chunk_offset = p.chunk_offset;
    if (!callback(v)) stop = true;
  };
  for (size_t i = 0; i <= chunks.size() && !stop; ++i) {
    // Everything queued that is older than the next chunk's first message is final.
    const uint64_t horizon = i < chunks.size() ? chunks[i]->message_start_time : UINT64_MAX;
    while (!queue.empty() && !stop && (queue.top().log_time < horizon || i == chunks.size())) {
      emit(queue.top());
      queue.pop();
    }
    if (i == chunks.size() || stop) break;
    const ChunkIndex& ci = *chunks[i];
    std::vector<uint8_t> raw(ci.chunk_length);
    const std::string where = "chunk at offset " + std::to_string(ci.chunk_start_offset);
    if (!read_at(ci.chunk_start_offset, raw.data(), raw.size()) || raw.size() < kRecordHeader ||
        raw[0] != static_cast<uint8_t>(Opcode::kChunk))
      throw InputError(path_, where, "chunk index does not point at a Chunk record");
    try {
      const ChunkHeader h = detail::decode_chunk(raw.data() + kRecordHeader, raw.size() - kRecordHeader);
      auto records = std::make_shared<std::vector<uint8_t>>(detail::decompress(h));
      if (h.uncompressed_crc != 0 && crc32(records->data(), records->size()) != h.uncompressed_crc)
        throw ParseError("uncompressed CRC mismatch");
      parse_chunk_records(
          *records,
          [&](const detail::MessageHeader& m, size_t pos) {
            if (!summary_.channels.count(m.channel_id))
              throw ParseError("message on unknown channel " + std::to_string(m.channel_id));
            if (!channel_ids.count(m.channel_id) || !time_wanted(filter, m.log_time)) return;
            queue.push({m.log_time, order++, records, pos, ci.chunk_start_offset});
          },
          [](const Schema&) {}, [](const Channel&) {});
    } catch (const ParseError& e) {
      throw InputError(path_, where, e.what());
    }
  }
}

ScanReport McapReader::scan(const MessageCallback& callback, const ReadFilter& filter) {
  ScanReport r;
  r.file_size = size_;
  scan_schemas_.clear();
  scan_channels_.clear();
  std::string summary_problem;
  const bool have_summary = read_summary(&summary_problem);
  if (have_summary) {
    scan_schemas_ = summary_.schemas;
    scan_channels_ = summary_.channels;
  }
  bool stop = false;
  uint32_t data_crc = crc32(kMagic, 8);
  bool data_crc_valid = true;  // false once bytes were skipped by a resync

  auto deliver = [&](const detail::MessageHeader& m, uint64_t chunk_offset) {
    if (stop) return;
    auto c = scan_channels_.find(m.channel_id);
    if (c == scan_channels_.end()) {
      ++r.orphan_messages;
      return;
    }
    if (!topic_wanted(filter, &c->second) || !time_wanted(filter, m.log_time)) return;
    ++r.messages;
    ++r.channel_message_counts[m.channel_id];
    r.message_start_time = std::min(r.message_start_time, m.log_time);
    r.message_end_time = std::max(r.message_end_time, m.log_time);
    if (!callback) return;
    MessageView v;
    v.channel = &c->second;
    auto s = scan_schemas_.find(c->second.schema_id);
    v.schema = s == scan_schemas_.end() ? nullptr : &s->second;
    v.sequence = m.sequence;
    v.log_time_ns = m.log_time;
    v.publish_time_ns = m.publish_time;
    v.data = m.data;
    v.size = m.size;
    v.chunk_offset = chunk_offset;
    if (!callback(v)) stop = true;
  };
  // Validates and (when deliver_now) delivers a chunk; returns "" when intact, else the reason.
  auto process_chunk = [&](const std::vector<uint8_t>& content, uint64_t chunk_offset, bool deliver_now,
                           bool* crc_checked) -> std::string {
    try {
      const ChunkHeader h = detail::decode_chunk(content.data(), content.size());
      if (h.records + h.records_size != content.data() + content.size())
        throw ParseError("records length does not match the record length");
      const std::vector<uint8_t> records = detail::decompress(h);
      if (h.uncompressed_crc != 0) {
        const uint32_t computed = crc32(records.data(), records.size());
        if (computed != h.uncompressed_crc)
          throw ParseError("uncompressed CRC mismatch (stored " + hex32(h.uncompressed_crc) + ", computed " +
                           hex32(computed) + ")");
        if (crc_checked) *crc_checked = true;
      }
      // Validate fully before delivering anything, so a bad chunk yields nothing half-way.
      std::vector<std::pair<detail::MessageHeader, size_t>> messages;
      std::vector<Schema> schemas;
      std::vector<Channel> channels;
      parse_chunk_records(
          records, [&](const detail::MessageHeader& m, size_t pos) { messages.emplace_back(m, pos); },
          [&](const Schema& s) { schemas.push_back(s); }, [&](const Channel& c) { channels.push_back(c); });
      if (!deliver_now) return "";
      for (auto& s : schemas) scan_schemas_.emplace(s.id, s);
      for (auto& c : channels) scan_channels_.emplace(c.id, c);
      r.compressions.insert(h.compression);
      for (const auto& [m, pos] : messages) deliver(m, chunk_offset);
      return "";
    } catch (const ParseError& e) {
      return e.what();
    }
  };
  // After damage at `from`: the next offset holding a Chunk record that decodes and checks.
  auto resync = [&](uint64_t from) -> uint64_t {
    std::vector<uint8_t> window(1 << 20);
    for (uint64_t base = from; base < size_; base += window.size() - 64) {
      const size_t n = static_cast<size_t>(std::min<uint64_t>(window.size(), size_ - base));
      if (!read_at(base, window.data(), n)) return size_;
      for (size_t i = 0; i + kRecordHeader + kChunkFixed + 4 <= n; ++i) {
        if (window[i] != static_cast<uint8_t>(Opcode::kChunk)) continue;
        const uint64_t at = base + i;
        const uint64_t len = detail::load_u64(&window[i + 1]);
        if (len < kChunkFixed + 8 || len > size_ - at - kRecordHeader) continue;
        const uint8_t* h = &window[i + kRecordHeader];
        const uint32_t comp_len = static_cast<uint32_t>(detail::load_u64(h + 28) & 0xFFFFFFFFu);
        if (comp_len != 0 && !(comp_len == 4 && i + kRecordHeader + kChunkFixed + 4 + 4 <= n &&
                               std::memcmp(h + kChunkFixed, "zstd", 4) == 0))
          continue;
        std::vector<uint8_t> content(len);
        if (!read_at(at + kRecordHeader, content.data(), len)) continue;
        bool crc_checked = false;
        if (process_chunk(content, at, false, &crc_checked).empty()) return at;
      }
      if (base + n >= size_) break;
    }
    return size_;
  };

  uint64_t pos = 8;
  bool first = true;
  std::vector<uint8_t> content;
  while (pos < size_ && !stop) {
    auto damage = [&](const std::string& what, bool try_resync) {
      Damage d{pos, size_, what};
      if (try_resync) d.resume = resync(pos + 1);
      r.damage.push_back(d);
      data_crc_valid = false;
      pos = d.resume;
    };
    uint8_t rh[kRecordHeader];
    if (size_ - pos < kRecordHeader) {
      r.truncated = true;
      damage("file ends inside a record header (" + std::to_string(size_ - pos) + " bytes left)", false);
      break;
    }
    read_at(pos, rh, sizeof rh);
    const uint8_t op = rh[0];
    const uint64_t len = detail::load_u64(rh + 1);
    const bool known = op >= 0x01 && op <= 0x0F;
    if (!known && op < 0x80) {
      damage("invalid opcode " + opcode_name(op), true);
      continue;
    }
    if (len > size_ - pos - kRecordHeader) {
      r.truncated = true;
      damage(opcode_name(op) + " record of " + std::to_string(len) + " bytes runs past the end of the file",
             true);
      continue;
    }
    if (first && op != static_cast<uint8_t>(Opcode::kHeader)) {
      damage("first record is " + opcode_name(op) + ", not Header", true);
      first = false;
      continue;
    }
    content.resize(len);
    if (!read_at(pos + kRecordHeader, content.data(), len)) {
      damage("read error", false);
      break;
    }
    const uint64_t record_start = pos;
    const uint64_t next = pos + kRecordHeader + len;
    const bool in_data_section = !r.data_end_seen;
    try {
      switch (static_cast<Opcode>(op)) {
        case Opcode::kHeader: {
          if (!first) throw ParseError("second Header record");
          Decoder d(content.data(), len, "Header");
          r.profile = d.str("profile");
          r.library = d.str("library");
          r.header_ok = true;
          break;
        }
        case Opcode::kSchema: {
          Schema s = detail::decode_schema(content.data(), len);
          if (!r.data_end_seen || !scan_schemas_.count(s.id)) scan_schemas_[s.id] = std::move(s);
          break;
        }
        case Opcode::kChannel: {
          Channel c = detail::decode_channel(content.data(), len);
          if (!r.data_end_seen || !scan_channels_.count(c.id)) scan_channels_[c.id] = std::move(c);
          break;
        }
        case Opcode::kMessage:
          if (!r.data_end_seen) deliver(detail::decode_message(content.data(), len), 0);
          break;
        case Opcode::kChunk: {
          bool crc_checked = false;
          const std::string problem = process_chunk(content, record_start, true, &crc_checked);
          if (crc_checked) ++r.chunk_crcs_checked;
          if (!problem.empty()) {
            ++r.chunks_bad;
            r.damage.push_back({record_start, next, "Chunk at " + std::to_string(record_start) + ": " + problem});
          } else {
            ++r.chunks_ok;
          }
          break;
        }
        case Opcode::kDataEnd: {
          Decoder d(content.data(), len, "DataEnd");
          const uint32_t stored = d.u32();
          r.data_end_seen = true;
          if (stored != 0) {
            r.data_crc_checked = true;
            r.data_crc_ok = data_crc_valid && stored == data_crc;
            if (!r.data_crc_ok && data_crc_valid)
              r.damage.push_back({8, record_start,
                                  "data section CRC mismatch (stored " + hex32(stored) + ", computed " +
                                      hex32(data_crc) + ")"});
          }
          break;
        }
        case Opcode::kFooter: {
          Decoder d(content.data(), len, "Footer");
          d.u64();
          d.u64();
          const uint32_t stored = d.u32();
          uint8_t magic[8];
          if (size_ - next < 8 || !read_at(next, magic, 8) || std::memcmp(magic, kMagic, 8) != 0)
            throw ParseError("Footer not followed by the trailing magic");
          r.footer_ok = true;
          if (stored != 0) {
            r.summary_crc_checked = true;
            r.summary_crc_ok = have_summary;
            if (!have_summary)
              r.damage.push_back({record_start, next, "summary: " + summary_problem});
          }
          if (next + 8 != size_)
            r.damage.push_back({next + 8, size_, std::to_string(size_ - next - 8) + " bytes after the trailing magic"});
          pos = size_;
          continue;
        }
        default: break;  // indexes, statistics, attachments, metadata, private records
      }
    } catch (const ParseError& e) {
      r.damage.push_back({record_start, next, opcode_name(op) + " record at " + std::to_string(record_start) +
                                                  ": " + e.what()});
    }
    if (in_data_section && op != static_cast<uint8_t>(Opcode::kDataEnd)) {
      data_crc = crc32_update(data_crc, rh, sizeof rh);
      data_crc = crc32_update(data_crc, content.data(), len);
    }
    first = false;
    pos = next;
  }
  if (!r.footer_ok && !stop && !r.truncated) {
    r.truncated = true;
    r.damage.push_back({size_, size_, "file ends without a Footer and trailing magic"});
  }
  if (r.messages == 0) r.message_start_time = 0;
  std::stable_sort(r.damage.begin(), r.damage.end(),
                   [](const Damage& a, const Damage& b) { return a.offset < b.offset; });
  return r;
}

}  // namespace kestrel::mcap
