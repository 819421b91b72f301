// Fuzz target: kestrel::rt::deserialize_cdr (XCDR1 with encapsulation header) for a few topic
// types; the first byte selects the type. Whatever decodes is re-serialised and decoded again.
// Contract: bad input throws kestrel::InputError / std::invalid_argument only.
#include <cstdint>
#include <stdexcept>
#include <string>

#include "kestrel/common/error.h"
#include "kestrel/rt/cdr.h"
#include "kestrel/rt/msgs.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using kestrel::rt::TopicType;
  if (size < 1) return 0;
  static const dds_topic_descriptor_t* const kTypes[] = {
      TopicType<sensor_msgs_msg_dds__Image_>::descriptor(),
      TopicType<sensor_msgs_msg_dds__CameraInfo_>::descriptor(),
      TopicType<sensor_msgs_msg_dds__PointCloud2_>::descriptor(),
      TopicType<nav_msgs_msg_dds__Path_>::descriptor(),
      TopicType<tf2_msgs_msg_dds__TFMessage_>::descriptor(),
      TopicType<kestrel_msg_dds__StereoFrame_>::descriptor(),
      TopicType<kestrel_msg_dds__OctreeDelta_>::descriptor(),
      TopicType<kestrel_msg_dds__Graph_>::descriptor(),
  };
  constexpr size_t kCount = sizeof(kTypes) / sizeof(kTypes[0]);
  const dds_topic_descriptor_t* type = kTypes[data[0] % kCount];
  try {
    std::shared_ptr<void> sample = kestrel::rt::deserialize_cdr(type, data + 1, size - 1, "<fuzz>");
    const std::vector<uint8_t> again = kestrel::rt::serialize_cdr(type, sample.get());
    (void)kestrel::rt::deserialize_cdr(type, again.data(), again.size(), "<fuzz-roundtrip>");
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
