// Live mode of `kestrel ground`: binds a GroundServer to the vehicle's DDS topics.
#pragma once

#include <atomic>

#include "kestrel/ground_station/ground_server.h"

namespace kestrel::ground {

/// Subscribes the map (/map/snapshot + /map/delta replica), /odom, /planner/path(_raw),
/// /planner/status and /kestrel/stats and feeds `server`; browser goals are published as
/// geometry_msgs/PoseStamped on /goal_pose (events QoS). Returns when `stop` becomes non-zero or
/// `duration_s` (> 0) passes. `domain_id` -1 = $KESTREL_DOMAIN_ID / Cyclone default.
void run_live(GroundServer& server, const std::atomic<int>& stop, double duration_s, int domain_id);

}  // namespace kestrel::ground
