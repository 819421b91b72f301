// XCDR1 (ROS 2 wire format) serialisation of Kestrel messages outside DDS: recording, replay,
// the ground station and tests decode/encode the exact bytes a ROS 2 node puts on the wire.
//
// The byte layout is the 4-byte RTPS encapsulation header (00 01 = CDR little-endian,
// 00 00 = CDR big-endian; options 00 00) followed by the CDR stream. Decoding validates the
// whole stream against the type (lengths, bounds, booleans) before touching memory, so
// truncated or hostile input is an error, never a crash.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/rt/message.h"

namespace kestrel::rt {

/// Little-endian XCDR1 bytes with encapsulation header.
std::vector<uint8_t> serialize_cdr(const dds_topic_descriptor_t* type, const void* sample);

/// A new sample of `type` (free with dds_sample_free(..., DDS_FREE_ALL) via the returned
/// shared_ptr's deleter). Throws kestrel::InputError(source, type name, reason) when the bytes
/// are not a valid serialisation of the type.
std::shared_ptr<void> deserialize_cdr(const dds_topic_descriptor_t* type, const uint8_t* data, size_t size,
                                      const std::string& source = "<cdr>");

template <class T>
MessagePtr<T> decode(const uint8_t* data, size_t size, const std::string& source = "<cdr>") {
  return std::static_pointer_cast<const T>(deserialize_cdr(TopicType<T>::descriptor(), data, size, source));
}

}  // namespace kestrel::rt
