// `kestrel map save OUT.bt|OUT.ot`: takes the latest /map/snapshot from a running mapper
// (reliable + transient-local, so it arrives as soon as the reader matches) and saves it atomically.
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <iostream>
#include <mutex>

#include <nlohmann/json.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/octomap_mapper/map_io.h"
#include "kestrel/rt/context.h"
#include "kestrel/rt/node.h"
#include "kestrel/rt/subscription.h"
#include "map_messages.h"

namespace kestrel::octomap_mapper {
namespace {

int run_map_save(const std::vector<std::string>& argv) {
  cli::Args args(argv, {"json"});
  if (args.positionals().size() != 1) throw cli::UsageError("expected exactly one output file (OUT.bt or OUT.ot)");
  const std::string out = args.positionals()[0];
  map_format_from_path(out);  // rejects other extensions before waiting on DDS
  const double timeout_s = args.get_double("timeout", 10.0);
  const std::string topic = rt::dds_topic_name(args.get("topic", "/map/snapshot"));
  rt::ContextOptions o;
  o.domain_id = static_cast<int>(args.get_int("domain", -1));
  o.process_name = "kestrel-map-save";
  const bool json = args.flag("json");
  args.reject_unknown();
  if (timeout_s <= 0) throw cli::UsageError("--timeout must be > 0");

  rt::Context context(o);
  rt::Strand strand("map-save", context.participant());
  std::mutex mutex;
  std::condition_variable cv;
  rt::MessagePtr<SnapshotMsg> latest;
  const auto t0 = std::chrono::steady_clock::now();
  {
    rt::Subscription<SnapshotMsg> sub(context, topic, rt::Qos::map(), &strand,
                                      [&](const rt::MessagePtr<SnapshotMsg>& m) {
                                        std::lock_guard<std::mutex> lock(mutex);
                                        latest = m;
                                        cv.notify_all();
                                      });
    std::unique_lock<std::mutex> lock(mutex);
    cv.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return latest != nullptr; });
    lock.unlock();
    strand.drain();
  }
  strand.stop();
  if (!latest) {
    std::cerr << "kestrel map save: no snapshot on '" << topic << "' within " << timeout_s
              << " s (is an octomap_mapper running on this domain?)\n";
    return cli::kFailure;
  }
  const double wait_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const OctreeSnapshot snapshot = snapshot_from_msg(*latest);
  const auto tree = tree_from_snapshot(snapshot);
  save_map(*tree, out);
  if (json) {
    nlohmann::json j = {{"file", out},
                        {"sequence", snapshot.sequence},
                        {"session", latest->session},
                        {"resolution", tree->getResolution()},
                        {"leaves", tree->getNumLeafNodes()},
                        {"snapshot_bytes", snapshot.data.size()},
                        {"wait_s", wait_s}};
    std::cout << j.dump(2) << std::endl;
  } else {
    std::cout << "saved " << out << ": sequence " << snapshot.sequence << ", session " << latest->session << ", "
              << tree->getNumLeafNodes() << " leaves, " << snapshot.data.size() << " snapshot bytes (waited "
              << wait_s << " s)\n";
  }
  return cli::kOk;
}

}  // namespace
}  // namespace kestrel::octomap_mapper

KESTREL_REGISTER_COMMAND("map save", "save the running mapper's map (latest /map/snapshot) to .bt/.ot",
                         "kestrel map save OUT.bt|OUT.ot [--timeout S (10)] [--topic /map/snapshot] [--domain N] "
                         "[--json]\n"
                         "  Subscribes the transient-local /map/snapshot, rebuilds the tree and saves it atomically.\n"
                         "  Exit 1 when no snapshot arrives within the timeout.",
                         kestrel::octomap_mapper::run_map_save);
