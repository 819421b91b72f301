// kestrel goal x,y,z: publishes one geometry_msgs/PoseStamped on /goal_pose (events QoS), like
// RViz's "2D Goal Pose", after waiting for a subscriber (volatile topics do not replay).
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <thread>

#include "kestrel/common/cli.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/convert.h"
#include "kestrel/rt/node.h"
#include "kestrel/rt/publisher.h"

namespace {

int run_goal(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv);
  if (args.positionals().size() != 1) throw kestrel::cli::UsageError("expected one position x,y,z");
  std::vector<double> xyz;
  {
    std::string s = args.positionals()[0];
    size_t pos = 0;
    while (true) {
      const size_t comma = s.find(',', pos);
      const std::string item = s.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
      char* end = nullptr;
      const double v = std::strtod(item.c_str(), &end);
      if (item.empty() || *end != '\0') throw kestrel::cli::UsageError("bad coordinate '" + item + "' in " + s);
      xyz.push_back(v);
      if (comma == std::string::npos) break;
      pos = comma + 1;
    }
  }
  if (xyz.size() != 3) throw kestrel::cli::UsageError("expected x,y,z (3 numbers)");
  const std::string frame = args.get("frame", "map");
  const double timeout_s = args.get_double("timeout", 10.0);
  const double yaw = args.get_double("yaw", 0.0);
  const std::string topic = args.get("topic", "/goal_pose");
  kestrel::rt::ContextOptions o;
  o.domain_id = static_cast<int>(args.get_int("domain", -1));
  o.dds_config = args.get("dds-config", "");
  o.process_name = "kestrel-goal";
  args.reject_unknown();

  kestrel::rt::Context context(o);
  kestrel::rt::Publisher<geometry_msgs_msg_dds__PoseStamped_> pub(context, kestrel::rt::dds_topic_name(topic),
                                                                   kestrel::rt::Qos::events());
  if (!pub.wait_for_remote_subscribers(1, timeout_s)) {
    std::cerr << "kestrel goal: no subscriber of " << pub.topic() << " within " << timeout_s << " s\n";
    return kestrel::cli::kFailure;
  }
  auto msg = kestrel::rt::make_message<geometry_msgs_msg_dds__PoseStamped_>();
  const Eigen::Isometry3d T = Eigen::Translation3d(xyz[0], xyz[1], xyz[2]) *
                              Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
  kestrel::rt::fill_header(msg->header, kestrel::rt::Clock::wall_ns(), frame);
  kestrel::rt::fill_pose(msg->pose, T);
  pub.publish(msg);
  // Reliable delivery completes asynchronously: give the writer time before it is deleted.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::cout << "published goal (" << xyz[0] << ", " << xyz[1] << ", " << xyz[2] << ") in frame " << frame << " on "
            << pub.topic() << "\n";
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("goal", "publish one goal pose on /goal_pose (like RViz 2D Goal Pose)",
                         "kestrel goal X,Y,Z [--frame map] [--yaw RAD] [--timeout 10] [--topic /goal_pose]\n"
                         "                   [--domain N] [--dds-config X]\n"
                         "Waits up to --timeout s for a subscriber (the planner), publishes once, exits 0;\n"
                         "exit 1 when nobody subscribed in time. Coordinates in metres. NaN is passed\n"
                         "through (for tests of the planner's input validation).\n",
                         run_goal);
