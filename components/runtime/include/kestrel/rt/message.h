// Owning, immutable message handles over idlc-generated C structs.
//
// A Kestrel message is the plain C struct idlc generates (e.g. sensor_msgs_msg_dds__Image_).
// Its strings and sequences are always allocated with Cyclone's allocator (dds_alloc /
// dds_string_dup, helpers below), so one deleter (dds_sample_free with DDS_FREE_ALL) frees
// any message however it was filled. Published messages are shared as
// std::shared_ptr<const T>: inside a process every subscriber receives the same object.
#pragma once

#include <dds/dds.h>

#include <cstring>
#include <memory>
#include <string>
#include <type_traits>

namespace kestrel::rt {

/// Maps a generated C type to its topic descriptor. Specialised by KESTREL_TOPIC_TYPE
/// (all kestrel_msgs types are declared in kestrel/rt/msgs.h).
template <class T>
struct TopicType;

#define KESTREL_TOPIC_TYPE(CType)                                         \
  template <>                                                             \
  struct TopicType<CType> {                                               \
    static const dds_topic_descriptor_t* descriptor() { return &CType##_desc; } \
  }

template <class T>
using MessagePtr = std::shared_ptr<const T>;

/// A zero-initialised message whose contents are freed with DDS_FREE_ALL.
template <class T>
std::shared_ptr<T> make_message() {
  void* raw = dds_alloc(sizeof(T));  // zeroed
  return std::shared_ptr<T>(static_cast<T*>(raw), [](T* p) {
    dds_sample_free(p, TopicType<T>::descriptor(), DDS_FREE_ALL);
  });
}

/// Replaces a string field, freeing the old value.
inline void set_string(char*& field, const std::string& value) {
  if (field) dds_free(field);
  field = dds_string_dup(value.c_str());
}
inline std::string get_string(const char* field) { return field ? std::string(field) : std::string(); }

/// Resizes a sequence field to `n` zeroed elements (old contents must be plain data or already
/// freed by the caller).
template <class Seq>
void resize_sequence(Seq& seq, size_t n) {
  using Elem = std::remove_pointer_t<decltype(seq._buffer)>;
  if (seq._release && seq._buffer) dds_free(seq._buffer);
  seq._buffer = n ? static_cast<Elem*>(dds_alloc(n * sizeof(Elem))) : nullptr;
  seq._length = static_cast<uint32_t>(n);
  seq._maximum = static_cast<uint32_t>(n);
  seq._release = true;
}

/// Copies `n` elements into a sequence field.
template <class Seq, class Elem>
void assign_sequence(Seq& seq, const Elem* data, size_t n) {
  resize_sequence(seq, n);
  if (n) std::memcpy(seq._buffer, data, n * sizeof(Elem));
}

}  // namespace kestrel::rt
