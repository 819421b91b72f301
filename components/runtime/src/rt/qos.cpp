#include "kestrel/rt/qos.h"

#include <stdexcept>

namespace kestrel::rt {

Qos Qos::by_name(const std::string& name) {
  if (name == "sensor") return sensor();
  if (name == "state") return state();
  if (name == "map") return map();
  if (name == "events") return events();
  if (name == "log") return log();
  if (name == "keep_all") return keep_all();
  throw std::invalid_argument("unknown QoS profile '" + name + "' (sensor|state|map|events|log)");
}

std::string Qos::describe() const {
  return std::string(reliable ? "reliable" : "best-effort") + ", " +
         (transient_local ? "transient-local" : "volatile") +
         (depth > 0 ? ", keep-last " + std::to_string(depth) : std::string(", keep-all")) +
         (max_samples > 0 ? ", max " + std::to_string(max_samples) + " samples" : std::string()) +
         (batch ? ", batched writes" : "");
}

dds_qos_t* make_dds_qos(const Qos& qos, bool for_reader) {
  dds_qos_t* q = dds_create_qos();
  if (qos.depth > 0) dds_qset_history(q, DDS_HISTORY_KEEP_LAST, qos.depth);
  else dds_qset_history(q, DDS_HISTORY_KEEP_ALL, DDS_LENGTH_UNLIMITED);
  if (qos.max_samples > 0) dds_qset_resource_limits(q, qos.max_samples, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  if (qos.reliable)
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_INFINITY);
  else
    dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  if (qos.transient_local) {
    dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
    dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, qos.depth > 0 ? qos.depth : 1000, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  } else {
    dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  }
  // ROS 2 (rmw_cyclonedds) speaks XCDR1 only; pinning it makes an accidental XCDR2-only type
  // fail at creation instead of silently not matching ROS peers.
  const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(q, 1, &xcdr1);
  if (for_reader) dds_qset_ignorelocal(q, DDS_IGNORELOCAL_PROCESS);
  else dds_qset_writer_data_lifecycle(q, false);
  return q;
}

}  // namespace kestrel::rt
