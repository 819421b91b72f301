// McapWriter: chunked, zstd-compressed, indexed MCAP output.
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <tuple>

#include "kestrel/common/log.h"
#include "mcap_codec.h"

namespace kestrel::mcap {

using detail::Encoder;

struct McapWriter::Impl {
  std::FILE* file = nullptr;
  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, Channel> channels;
  std::map<uint16_t, uint32_t> next_sequence;
  // Open chunk.
  std::vector<uint8_t> chunk;  // uncompressed records
  uint64_t chunk_start = UINT64_MAX, chunk_end = 0;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_message_index;  // (log_time, offset)
  std::vector<ChunkIndex> chunk_indexes;
  struct MetadataIndexEntry {
    uint64_t offset, length;
    std::string name;
  };
  std::vector<MetadataIndexEntry> metadata_indexes;
  bool in_summary = false;
  uint32_t summary_crc = 0;
  std::vector<uint8_t> scratch;
};

McapWriter::McapWriter(const std::string& path, WriterOptions options)
    : options_(std::move(options)), impl_(std::make_unique<Impl>()) {
  if (options_.compression == Compression::kZstd && (options_.zstd_level < 1 || options_.zstd_level > 22))
    throw std::invalid_argument("McapWriter: zstd_level must be 1..22, got " + std::to_string(options_.zstd_level));
  impl_->file = std::fopen(path.c_str(), "wb");
  if (!impl_->file) throw std::runtime_error("McapWriter: cannot create " + path + ": " + std::strerror(errno));
  write_raw(kMagic, sizeof kMagic);
  std::vector<uint8_t> content;
  Encoder e(content);
  e.str(options_.profile);
  e.str(options_.library);
  std::vector<uint8_t> record;
  append_record(record, Opcode::kHeader, content);
  write_raw(record.data(), record.size());
}

McapWriter::~McapWriter() {
  try {
    close();
  } catch (const std::exception& e) {
    KLOG_ERROR("mcap", "closing the recording failed: " << e.what());
  }
}

void McapWriter::append_record(std::vector<uint8_t>& out, Opcode op, const std::vector<uint8_t>& content) {
  Encoder e(out);
  e.u8(static_cast<uint8_t>(op));
  e.u64(content.size());
  e.bytes(content.data(), content.size());
}

void McapWriter::write_raw(const uint8_t* data, size_t size) {
  if (size == 0) return;
  if (std::fwrite(data, 1, size, impl_->file) != size)
    throw std::runtime_error(std::string("McapWriter: write failed: ") + std::strerror(errno));
  if (options_.emit_crcs) {
    if (impl_->in_summary)
      impl_->summary_crc = crc32_update(impl_->summary_crc, data, size);
    else
      data_crc_ = crc32_update(data_crc_, data, size);
  }
  file_offset_ += size;
}

uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding,
                                const std::string& text) {
  return add_schema(name, encoding, std::vector<uint8_t>(text.begin(), text.end()));
}

uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding,
                                const std::vector<uint8_t>& data) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) throw std::invalid_argument("McapWriter::add_schema after close()");
  for (const auto& [id, s] : impl_->schemas)
    if (s.name == name && s.encoding == encoding && s.data == data) return id;
  if (impl_->schemas.size() >= 65535) throw std::invalid_argument("McapWriter: too many schemas");
  Schema s{static_cast<uint16_t>(impl_->schemas.size() + 1), name, encoding, data};
  // Schema and Channel records go straight to the data section (before any chunk that is still
  // being filled), so a damaged chunk never takes the definitions of later messages with it.
  std::vector<uint8_t> content, record;
  detail::encode_schema(content, s);
  append_record(record, Opcode::kSchema, content);
  write_raw(record.data(), record.size());
  impl_->schemas[s.id] = s;
  stats_.schema_count = static_cast<uint16_t>(impl_->schemas.size());
  return s.id;
}

uint16_t McapWriter::add_channel(uint16_t schema_id, const std::string& topic,
                                 const std::string& message_encoding,
                                 const std::map<std::string, std::string>& metadata) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) throw std::invalid_argument("McapWriter::add_channel after close()");
  if (schema_id != 0 && !impl_->schemas.count(schema_id))
    throw std::invalid_argument("McapWriter::add_channel: unknown schema id " + std::to_string(schema_id));
  if (topic.empty()) throw std::invalid_argument("McapWriter::add_channel: empty topic");
  if (impl_->channels.size() >= 65535) throw std::invalid_argument("McapWriter: too many channels");
  Channel c{static_cast<uint16_t>(impl_->channels.size()), schema_id, topic, message_encoding, metadata};
  std::vector<uint8_t> content, record;
  detail::encode_channel(content, c);
  append_record(record, Opcode::kChannel, content);
  write_raw(record.data(), record.size());
  impl_->channels[c.id] = c;
  stats_.channel_count = static_cast<uint32_t>(impl_->channels.size());
  return c.id;
}

void McapWriter::write(uint16_t channel_id, uint64_t log_time_ns, uint64_t publish_time_ns, const uint8_t* data,
                       size_t size) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) throw std::invalid_argument("McapWriter::write after close()");
  if (!impl_->channels.count(channel_id))
    throw std::invalid_argument("McapWriter::write: unknown channel id " + std::to_string(channel_id));
  if (size > 0 && data == nullptr) throw std::invalid_argument("McapWriter::write: null data");
  const bool chunked = options_.chunk_size > 0;
  std::vector<uint8_t>& out = chunked ? impl_->chunk : impl_->scratch;
  if (!chunked) out.clear();
  const uint64_t offset = out.size();
  Encoder e(out);
  e.u8(static_cast<uint8_t>(Opcode::kMessage));
  e.u64(2 + 4 + 8 + 8 + size);
  e.u16(channel_id);
  e.u32(impl_->next_sequence[channel_id]++);
  e.u64(log_time_ns);
  e.u64(publish_time_ns);
  e.bytes(data, size);

  if (stats_.message_count == 0) {
    stats_.message_start_time = log_time_ns;
    stats_.message_end_time = log_time_ns;
  }
  stats_.message_start_time = std::min(stats_.message_start_time, log_time_ns);
  stats_.message_end_time = std::max(stats_.message_end_time, log_time_ns);
  ++stats_.message_count;
  ++stats_.channel_message_counts[channel_id];

  if (!chunked) {
    write_raw(out.data(), out.size());
    return;
  }
  impl_->chunk_start = std::min(impl_->chunk_start, log_time_ns);
  impl_->chunk_end = std::max(impl_->chunk_end, log_time_ns);
  impl_->chunk_message_index[channel_id].emplace_back(log_time_ns, offset);
  if (impl_->chunk.size() >= options_.chunk_size) finish_chunk();
}

void McapWriter::finish_chunk() {
  Impl& m = *impl_;
  if (m.chunk.empty()) return;
  ChunkIndex index;
  index.message_start_time = m.chunk_start;
  index.message_end_time = m.chunk_end;
  index.uncompressed_size = m.chunk.size();
  const uint32_t crc = options_.emit_crcs ? crc32(m.chunk.data(), m.chunk.size()) : 0;
  std::vector<uint8_t> compressed;
  const std::vector<uint8_t>* records = &m.chunk;
  if (options_.compression == Compression::kZstd) {
    compressed = detail::zstd_compress(m.chunk.data(), m.chunk.size(), options_.zstd_level);
    records = &compressed;
    index.compression = "zstd";
  }
  index.compressed_size = records->size();

  std::vector<uint8_t> head;
  Encoder e(head);
  const std::string& comp = index.compression;
  e.u8(static_cast<uint8_t>(Opcode::kChunk));
  e.u64(8 + 8 + 8 + 4 + 4 + comp.size() + 8 + records->size());
  e.u64(index.message_start_time);
  e.u64(index.message_end_time);
  e.u64(index.uncompressed_size);
  e.u32(crc);
  e.str(comp);
  e.u64(records->size());
  index.chunk_start_offset = file_offset_;
  write_raw(head.data(), head.size());
  write_raw(records->data(), records->size());
  index.chunk_length = file_offset_ - index.chunk_start_offset;

  if (options_.emit_message_indexes) {
    const uint64_t indexes_start = file_offset_;
    for (const auto& [channel_id, entries] : m.chunk_message_index) {
      std::vector<uint8_t> content, record;
      Encoder c(content);
      c.u16(channel_id);
      c.u32(static_cast<uint32_t>(entries.size() * 16));
      for (const auto& [t, off] : entries) {
        c.u64(t);
        c.u64(off);
      }
      append_record(record, Opcode::kMessageIndex, content);
      index.message_index_offsets[channel_id] = file_offset_;
      write_raw(record.data(), record.size());
    }
    index.message_index_length = file_offset_ - indexes_start;
  }
  m.chunk_indexes.push_back(std::move(index));
  ++stats_.chunk_count;
  m.chunk.clear();
  m.chunk_message_index.clear();
  m.chunk_start = UINT64_MAX;
  m.chunk_end = 0;
}

void McapWriter::add_metadata(const std::string& name, const std::map<std::string, std::string>& values) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) throw std::invalid_argument("McapWriter::add_metadata after close()");
  std::vector<uint8_t> content, record;
  Encoder e(content);
  e.str(name);
  e.string_map(values);
  append_record(record, Opcode::kMetadata, content);
  impl_->metadata_indexes.push_back({file_offset_, record.size(), name});
  write_raw(record.data(), record.size());
  ++stats_.metadata_count;
}

void McapWriter::flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) return;
  finish_chunk();
  std::fflush(impl_->file);
}

void McapWriter::close() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) return;
  closed_ = true;
  Impl& m = *impl_;
  finish_chunk();
  {
    std::vector<uint8_t> content, record;
    Encoder(content).u32(options_.emit_crcs ? data_crc_ : 0);
    append_record(record, Opcode::kDataEnd, content);
    write_raw(record.data(), record.size());
  }
  uint64_t summary_start = 0, summary_offset_start = 0;
  m.in_summary = true;
  if (options_.emit_summary) {
    summary_start = file_offset_;
    struct Group {
      Opcode op;
      uint64_t start, length;
    };
    std::vector<Group> groups;
    auto write_group = [&](Opcode op, const std::vector<std::vector<uint8_t>>& contents) {
      if (contents.empty()) return;
      const uint64_t start = file_offset_;
      for (const auto& c : contents) {
        std::vector<uint8_t> record;
        append_record(record, op, c);
        write_raw(record.data(), record.size());
      }
      groups.push_back({op, start, file_offset_ - start});
    };
    std::vector<std::vector<uint8_t>> contents;
    for (const auto& [id, s] : m.schemas) detail::encode_schema(contents.emplace_back(), s);
    write_group(Opcode::kSchema, contents);
    contents.clear();
    for (const auto& [id, c] : m.channels) detail::encode_channel(contents.emplace_back(), c);
    write_group(Opcode::kChannel, contents);
    contents.clear();
    detail::encode_statistics(contents.emplace_back(), stats_);
    write_group(Opcode::kStatistics, contents);
    contents.clear();
    for (const auto& ci : m.chunk_indexes) detail::encode_chunk_index(contents.emplace_back(), ci);
    write_group(Opcode::kChunkIndex, contents);
    contents.clear();
    for (const auto& mi : m.metadata_indexes) {
      Encoder e(contents.emplace_back());
      e.u64(mi.offset);
      e.u64(mi.length);
      e.str(mi.name);
    }
    write_group(Opcode::kMetadataIndex, contents);
    summary_offset_start = file_offset_;
    for (const auto& g : groups) {
      std::vector<uint8_t> content, record;
      Encoder e(content);
      e.u8(static_cast<uint8_t>(g.op));
      e.u64(g.start);
      e.u64(g.length);
      append_record(record, Opcode::kSummaryOffset, content);
      write_raw(record.data(), record.size());
    }
  }
  // Footer: the summary CRC covers the summary, the summary offsets and the footer up to and
  // including summary_offset_start.
  std::vector<uint8_t> footer;
  Encoder e(footer);
  e.u8(static_cast<uint8_t>(Opcode::kFooter));
  e.u64(8 + 8 + 4);
  e.u64(summary_start);
  e.u64(summary_offset_start);
  write_raw(footer.data(), footer.size());
  std::vector<uint8_t> tail;
  Encoder t(tail);
  t.u32(options_.emit_crcs && options_.emit_summary ? m.summary_crc : 0);
  t.bytes(kMagic, sizeof kMagic);
  write_raw(tail.data(), tail.size());
  const bool flushed = std::fflush(m.file) == 0;
  const bool closed_ok = std::fclose(m.file) == 0;
  m.file = nullptr;
  if (!flushed || !closed_ok) throw std::runtime_error("McapWriter: flushing the file failed");
}

}  // namespace kestrel::mcap
