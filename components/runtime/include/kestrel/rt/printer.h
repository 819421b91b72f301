// Human-readable (YAML-like) text of any Kestrel message, for `kestrel topic echo`. Large
// byte arrays (image pixels, cloud points, octree streams) are summarised by their length.
#pragma once

#include <dds/dds.h>

#include <string>

namespace kestrel::rt {

/// `sample` points to a message of type `type`. Returns "" for types without a printer.
std::string format_message(const dds_topic_descriptor_t* type, const void* sample);

}  // namespace kestrel::rt
