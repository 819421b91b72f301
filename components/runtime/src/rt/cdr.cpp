#include "kestrel/rt/cdr.h"

#include <dds/ddsi/ddsi_cdrstream.h>
#include <dds/ddsi/ddsi_serdata_default.h>

#include <cstring>

#include "kestrel/common/error.h"

namespace kestrel::rt {

namespace {
// Cyclone's stream functions take a "default sertype"; only the descriptor-derived fields are
// used by normalize/read, so a zeroed one carrying size, alignment, flags and ops suffices.
ddsi_sertype_default make_sertype(const dds_topic_descriptor_t* type) {
  ddsi_sertype_default st;
  std::memset(&st, 0, sizeof(st));
  st.encoding_format = CDR_ENC_FORMAT_PLAIN;
  st.write_encoding_version = CDR_ENC_VERSION_1;
  st.type.size = type->m_size;
  st.type.align = type->m_align;
  st.type.flagset = type->m_flagset;
  st.type.ops.ops = const_cast<uint32_t*>(type->m_ops);
  st.type.ops.nops = dds_stream_countops(type->m_ops, type->m_nkeys, type->m_keys);
  return st;
}
}  // namespace

std::vector<uint8_t> serialize_cdr(const dds_topic_descriptor_t* type, const void* sample) {
  dds_ostreamLE_t os;
  dds_ostreamLE_init(&os, 0, CDR_ENC_VERSION_1);
  dds_stream_writeLE(&os, static_cast<const char*>(sample), type->m_ops);
  std::vector<uint8_t> out(4 + os.x.m_index);
  out[0] = 0x00;
  out[1] = 0x01;  // CDR_LE
  out[2] = 0x00;
  out[3] = 0x00;
  if (os.x.m_index) std::memcpy(out.data() + 4, os.x.m_buffer, os.x.m_index);
  dds_ostreamLE_fini(&os);
  return out;
}

std::shared_ptr<void> deserialize_cdr(const dds_topic_descriptor_t* type, const uint8_t* data, size_t size,
                                      const std::string& source) {
  const std::string name = type->m_typename;
  if (size < 4) throw InputError(source, name, "CDR payload shorter than its 4-byte encapsulation header");
  if (size > 0xffffffffu) throw InputError(source, name, "CDR payload larger than 4 GiB");
  const uint16_t kind = static_cast<uint16_t>((data[0] << 8) | data[1]);
  bool big_endian;
  if (kind == 0x0001) big_endian = false;
  else if (kind == 0x0000) big_endian = true;
  else
    throw InputError(source, name, "unsupported encapsulation 0x" + std::to_string(kind) +
                                       " (only XCDR1 CDR_LE/CDR_BE, as ROS 2 uses)");
  // normalize works in place (byte swap + validation), so copy the body first.
  std::vector<uint8_t> body(data + 4, data + size);
  const bool host_is_big = DDSRT_ENDIAN == DDSRT_BIG_ENDIAN;
  const ddsi_sertype_default st = make_sertype(type);
  uint32_t actual = 0;
  if (body.empty() ||
      !dds_stream_normalize(body.data(), static_cast<uint32_t>(body.size()), big_endian != host_is_big,
                            CDR_ENC_VERSION_1, &st, false, &actual))
    throw InputError(source, name, "payload of " + std::to_string(size) + " bytes is not a valid serialisation");
  void* sample = dds_alloc(type->m_size);
  dds_istream_t is;
  dds_istream_init(&is, actual, body.data(), CDR_ENC_VERSION_1);
  dds_stream_read(&is, static_cast<char*>(sample), type->m_ops);
  dds_istream_fini(&is);
  return std::shared_ptr<void>(sample, [type](void* p) { dds_sample_free(p, type, DDS_FREE_ALL); });
}

}  // namespace kestrel::rt
