// MCAP record field codecs, CRC-32 and chunk compression.
#include "mcap_codec.h"

#include <zstd.h>

#include <array>
#include <cstdio>

namespace kestrel::mcap {

const uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

std::string opcode_name(uint8_t opcode) {
  static const char* const kNames[] = {"",           "Header",         "Footer",     "Schema",
                                       "Channel",    "Message",        "Chunk",      "MessageIndex",
                                       "ChunkIndex", "Attachment",     "AttachmentIndex",
                                       "Statistics", "Metadata",       "MetadataIndex",
                                       "SummaryOffset", "DataEnd"};
  if (opcode >= 1 && opcode <= 0x0F) return kNames[opcode];
  char buf[24];
  std::snprintf(buf, sizeof buf, "unknown(0x%02X)", opcode);
  return buf;
}

namespace {
// tables[k][b]: CRC of byte b followed by k zero bytes (slicing-by-8).
struct CrcTables {
  std::array<std::array<uint32_t, 256>, 8> t{};
  CrcTables() {
    for (uint32_t b = 0; b < 256; ++b) {
      uint32_t c = b;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
      t[0][b] = c;
    }
    for (int k = 1; k < 8; ++k)
      for (uint32_t b = 0; b < 256; ++b) t[k][b] = (t[k - 1][b] >> 8) ^ t[0][t[k - 1][b] & 0xFFu];
  }
};
const CrcTables& crc_tables() {
  static const CrcTables tables;
  return tables;
}
}  // namespace

uint32_t crc32_bytewise(uint32_t crc, const void* data, size_t size) {
  const auto& t = crc_tables().t[0];
  const auto* p = static_cast<const uint8_t*>(data);
  crc = ~crc;
  for (size_t i = 0; i < size; ++i) crc = (crc >> 8) ^ t[(crc ^ p[i]) & 0xFFu];
  return ~crc;
}

uint32_t crc32_update(uint32_t crc, const void* data, size_t size) {
  const auto& t = crc_tables().t;
  const auto* p = static_cast<const uint8_t*>(data);
  crc = ~crc;
  while (size >= 8) {
    // Byte-wise loads keep this endian- and alignment-independent.
    const uint32_t lo = crc ^ (static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 |
                               static_cast<uint32_t>(p[2]) << 16 | static_cast<uint32_t>(p[3]) << 24);
    crc = t[7][lo & 0xFF] ^ t[6][(lo >> 8) & 0xFF] ^ t[5][(lo >> 16) & 0xFF] ^ t[4][lo >> 24] ^ t[3][p[4]] ^
          t[2][p[5]] ^ t[1][p[6]] ^ t[0][p[7]];
    p += 8;
    size -= 8;
  }
  while (size--) crc = (crc >> 8) ^ t[0][(crc ^ *p++) & 0xFFu];
  return ~crc;
}

namespace detail {

void Encoder::string_map(const std::map<std::string, std::string>& m) {
  uint64_t n = 0;
  for (const auto& [k, v] : m) n += 8 + k.size() + v.size();
  u32(static_cast<uint32_t>(n));
  for (const auto& [k, v] : m) {
    str(k);
    str(v);
  }
}

void Encoder::u16_u64_map(const std::map<uint16_t, uint64_t>& m) {
  u32(static_cast<uint32_t>(m.size() * 10));
  for (const auto& [k, v] : m) {
    u16(k);
    u64(v);
  }
}

std::map<std::string, std::string> Decoder::string_map(const char* field) {
  const uint32_t n = u32();
  Decoder sub(blob(n, field), n, record_);
  std::map<std::string, std::string> m;
  while (sub.remaining() > 0) {
    std::string k = sub.str(field);
    m[k] = sub.str(field);
  }
  return m;
}

std::map<uint16_t, uint64_t> Decoder::u16_u64_map(const char* field) {
  const uint32_t n = u32();
  if (n % 10 != 0) throw ParseError(std::string(record_) + "." + field + ": map length not a multiple of 10");
  Decoder sub(blob(n, field), n, record_);
  std::map<uint16_t, uint64_t> m;
  while (sub.remaining() > 0) {
    const uint16_t k = sub.u16();
    m[k] = sub.u64();
  }
  return m;
}

void encode_schema(std::vector<uint8_t>& out, const Schema& s) {
  Encoder e(out);
  e.u16(s.id);
  e.str(s.name);
  e.str(s.encoding);
  e.u32(static_cast<uint32_t>(s.data.size()));
  e.bytes(s.data.data(), s.data.size());
}

Schema decode_schema(const uint8_t* data, size_t size) {
  Decoder d(data, size, "Schema");
  Schema s;
  s.id = d.u16();
  s.name = d.str("name");
  s.encoding = d.str("encoding");
  const uint32_t n = d.u32();
  const uint8_t* p = d.blob(n, "data");
  s.data.assign(p, p + n);
  return s;
}

void encode_channel(std::vector<uint8_t>& out, const Channel& c) {
  Encoder e(out);
  e.u16(c.id);
  e.u16(c.schema_id);
  e.str(c.topic);
  e.str(c.message_encoding);
  e.string_map(c.metadata);
}

Channel decode_channel(const uint8_t* data, size_t size) {
  Decoder d(data, size, "Channel");
  Channel c;
  c.id = d.u16();
  c.schema_id = d.u16();
  c.topic = d.str("topic");
  c.message_encoding = d.str("message_encoding");
  c.metadata = d.string_map("metadata");
  return c;
}

void encode_chunk_index(std::vector<uint8_t>& out, const ChunkIndex& c) {
  Encoder e(out);
  e.u64(c.message_start_time);
  e.u64(c.message_end_time);
  e.u64(c.chunk_start_offset);
  e.u64(c.chunk_length);
  e.u16_u64_map(c.message_index_offsets);
  e.u64(c.message_index_length);
  e.str(c.compression);
  e.u64(c.compressed_size);
  e.u64(c.uncompressed_size);
}

ChunkIndex decode_chunk_index(const uint8_t* data, size_t size) {
  Decoder d(data, size, "ChunkIndex");
  ChunkIndex c;
  c.message_start_time = d.u64();
  c.message_end_time = d.u64();
  c.chunk_start_offset = d.u64();
  c.chunk_length = d.u64();
  c.message_index_offsets = d.u16_u64_map("message_index_offsets");
  c.message_index_length = d.u64();
  c.compression = d.str("compression");
  c.compressed_size = d.u64();
  c.uncompressed_size = d.u64();
  return c;
}

void encode_statistics(std::vector<uint8_t>& out, const Statistics& s) {
  Encoder e(out);
  e.u64(s.message_count);
  e.u16(s.schema_count);
  e.u32(s.channel_count);
  e.u32(s.attachment_count);
  e.u32(s.metadata_count);
  e.u32(s.chunk_count);
  e.u64(s.message_start_time);
  e.u64(s.message_end_time);
  e.u16_u64_map(s.channel_message_counts);
}

Statistics decode_statistics(const uint8_t* data, size_t size) {
  Decoder d(data, size, "Statistics");
  Statistics s;
  s.message_count = d.u64();
  s.schema_count = d.u16();
  s.channel_count = d.u32();
  s.attachment_count = d.u32();
  s.metadata_count = d.u32();
  s.chunk_count = d.u32();
  s.message_start_time = d.u64();
  s.message_end_time = d.u64();
  s.channel_message_counts = d.u16_u64_map("channel_message_counts");
  return s;
}

MessageHeader decode_message(const uint8_t* data, size_t size) {
  Decoder d(data, size, "Message");
  MessageHeader m;
  m.channel_id = d.u16();
  m.sequence = d.u32();
  m.log_time = d.u64();
  m.publish_time = d.u64();
  m.size = d.remaining();
  m.data = d.pos();
  return m;
}

ChunkHeader decode_chunk(const uint8_t* data, size_t size) {
  Decoder d(data, size, "Chunk");
  ChunkHeader c;
  c.message_start_time = d.u64();
  c.message_end_time = d.u64();
  c.uncompressed_size = d.u64();
  c.uncompressed_crc = d.u32();
  c.compression = d.str("compression");
  c.records_size = d.u64();
  c.records = d.blob(c.records_size, "records");
  return c;
}

std::vector<uint8_t> decompress(const ChunkHeader& chunk) {
  if (chunk.compression.empty()) {
    if (chunk.records_size != chunk.uncompressed_size)
      throw ParseError("Chunk: uncompressed chunk of " + std::to_string(chunk.records_size) +
                       " bytes but uncompressed_size says " + std::to_string(chunk.uncompressed_size));
    return std::vector<uint8_t>(chunk.records, chunk.records + chunk.records_size);
  }
  if (chunk.compression != "zstd")
    throw ParseError("Chunk: unsupported compression \"" + chunk.compression + "\" (supported: \"\", zstd)");
  // Guard against absurd sizes from a damaged header before allocating.
  if (chunk.uncompressed_size > (uint64_t{1} << 34))
    throw ParseError("Chunk: implausible uncompressed_size " + std::to_string(chunk.uncompressed_size));
  // The zstd frames say how much they hold (or bound it: a block is >= 4 bytes and decodes to
  // <= 128 KiB), so a damaged uncompressed_size is caught before allocating it (fuzz_mcap: a
  // 1.6 KB file asked for a 4 GB buffer).
  uint64_t stated = 0;
  bool all_known = true;
  for (size_t off = 0; off < chunk.records_size;) {
    const uint8_t* frame = chunk.records + off;
    const size_t left = static_cast<size_t>(chunk.records_size - off);
    const size_t frame_size = ZSTD_findFrameCompressedSize(frame, left);
    if (ZSTD_isError(frame_size)) throw ParseError(std::string("Chunk: zstd: ") + ZSTD_getErrorName(frame_size));
    const unsigned long long content = ZSTD_getFrameContentSize(frame, left);
    if (content == ZSTD_CONTENTSIZE_ERROR) throw ParseError("Chunk: zstd: bad frame header");
    if (content == ZSTD_CONTENTSIZE_UNKNOWN)
      all_known = false;
    else
      stated += content;
    off += frame_size;
  }
  const uint64_t bound = (chunk.records_size / 4 + 1) * (uint64_t{128} << 10);
  if (all_known ? stated != chunk.uncompressed_size : chunk.uncompressed_size > bound)
    throw ParseError("Chunk: uncompressed_size " + std::to_string(chunk.uncompressed_size) + " disagrees with the " +
                     std::to_string(chunk.records_size) + " bytes of zstd frames" +
                     (all_known ? " (they hold " + std::to_string(stated) + ")" : ""));
  std::vector<uint8_t> out(chunk.uncompressed_size);
  const size_t n = ZSTD_decompress(out.data(), out.size(), chunk.records, chunk.records_size);
  if (ZSTD_isError(n)) throw ParseError(std::string("Chunk: zstd: ") + ZSTD_getErrorName(n));
  if (n != chunk.uncompressed_size)
    throw ParseError("Chunk: zstd produced " + std::to_string(n) + " bytes, uncompressed_size says " +
                     std::to_string(chunk.uncompressed_size));
  return out;
}

std::vector<uint8_t> zstd_compress(const uint8_t* data, size_t size, int level) {
  std::vector<uint8_t> out(ZSTD_compressBound(size));
  const size_t n = ZSTD_compress(out.data(), out.size(), data, size, level);
  if (ZSTD_isError(n)) throw std::runtime_error(std::string("zstd compress: ") + ZSTD_getErrorName(n));
  out.resize(n);
  return out;
}

}  // namespace detail
}  // namespace kestrel::mcap
