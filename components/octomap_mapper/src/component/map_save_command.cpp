// `kestrel map save OUT.bt|OUT.ot`: joins a running mapper's /map/snapshot + /map/delta as a late
// replica (both reliable + transient-local, so the history arrives as soon as the readers match),
// waits until nothing new arrives for --settle seconds and saves the replica's tree atomically.
#include <algorithm>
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
  const double settle_s = args.get_double("settle", 0.3);
  const std::string topic = rt::dds_topic_name(args.get("topic", "/map/snapshot"));
  const std::string delta_topic = rt::dds_topic_name(args.get("delta-topic", "/map/delta"));
  rt::ContextOptions o;
  o.domain_id = static_cast<int>(args.get_int("domain", -1));
  o.process_name = "kestrel-map-save";
  const bool json = args.flag("json");
  args.reject_unknown();
  if (timeout_s <= 0) throw cli::UsageError("--timeout must be > 0");
  if (settle_s < 0) throw cli::UsageError("--settle must be >= 0");

  // The latest snapshot alone can be several deltas old (snapshots are periodic), so this is a
  // late-joining replica: snapshot + the transient-local delta history, exactly like the planner.
  rt::Context context(o);
  rt::Strand strand("map-save", context.participant());
  std::mutex mutex;
  std::condition_variable cv;
  TopicMapReplica replica;
  bool any_snapshot = false;
  std::string bad_input;
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  Clock::time_point last_message = t0, synced_at{};
  auto guarded = [&](auto&& apply) {
    std::lock_guard<std::mutex> lock(mutex);
    try {
      apply();
    } catch (const InputError& e) {
      bad_input = e.what();
    }
    last_message = Clock::now();
    if (replica.synced() && synced_at == Clock::time_point{}) synced_at = last_message;
    cv.notify_all();
  };
  {
    rt::Subscription<SnapshotMsg> snapshots(context, topic, rt::Qos::map(), &strand,
                                            [&](const rt::MessagePtr<SnapshotMsg>& m) {
                                              guarded([&] {
                                                any_snapshot = true;
                                                replica.on_snapshot(*m);
                                              });
                                            });
    rt::Subscription<DeltaMsg> deltas(context, delta_topic, rt::Qos::log(), &strand,
                                      [&](const rt::MessagePtr<DeltaMsg>& m) { guarded([&] { replica.on_delta(*m); }); });
    std::unique_lock<std::mutex> lock(mutex);
    const auto deadline = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s));
    const auto settle = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(settle_s));
    // Synced, then no new sample for `settle`: the transient-local history has been delivered.
    while (Clock::now() < deadline) {
      if (replica.synced() && Clock::now() - last_message >= settle) break;
      cv.wait_until(lock, replica.synced() ? std::min(deadline, last_message + settle) : deadline);
    }
    lock.unlock();
    strand.drain();
  }
  strand.stop();
  if (!replica.synced() || !replica.tree()) {
    std::cerr << "kestrel map save: no " << (any_snapshot ? "usable " : "") << "snapshot on '" << topic << "' within "
              << timeout_s << " s (is an octomap_mapper running on this domain?)"
              << (bad_input.empty() ? "" : " last bad input: " + bad_input) << "\n";
    return cli::kFailure;
  }
  const double wait_s = std::chrono::duration<double>(synced_at - t0).count();
  const octomap::OcTree& tree = *replica.tree();
  save_map(tree, out);
  if (json) {
    nlohmann::json j = {{"file", out},
                        {"sequence", replica.sequence()},
                        {"session", replica.session()},
                        {"resolution", tree.getResolution()},
                        {"leaves", tree.getNumLeafNodes()},
                        {"snapshots_applied", replica.snapshots_applied()},
                        {"deltas_applied", replica.deltas_applied()},
                        {"wait_s", wait_s}};
    std::cout << j.dump(2) << std::endl;
  } else {
    std::cout << "saved " << out << ": sequence " << replica.sequence() << ", session " << replica.session() << ", "
              << tree.getNumLeafNodes() << " leaves (" << replica.deltas_applied()
              << " deltas on top of the snapshot; synced after " << wait_s << " s)\n";
  }
  return cli::kOk;
}

}  // namespace
}  // namespace kestrel::octomap_mapper

KESTREL_REGISTER_COMMAND("map save", "save the running mapper's newest map (snapshot + deltas) to .bt/.ot",
                         "kestrel map save OUT.bt|OUT.ot [--timeout S (10)] [--topic /map/snapshot] [--domain N] "
                         "[--delta-topic /map/delta] [--settle S (0.3)] [--json]\n"
                         "  Rebuilds the map from the transient-local /map/snapshot plus the deltas published after it\n"
                         "  (so the file holds the newest map state, not the last periodic snapshot) and saves it atomically.\n"
                         "  Exit 1 when no snapshot arrives within the timeout.",
                         kestrel::octomap_mapper::run_map_save);
