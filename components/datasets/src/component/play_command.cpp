// `kestrel dataset play DIR ...`: composes one dataset_player in this process (Context +
// ComponentHost, as `kestrel launch` does) and exits when the dataset ends.
#include <yaml-cpp/yaml.h>

#include <cstdio>

#include "dataset_player_component.h"
#include "kestrel/common/cli.h"
#include "kestrel/common/log.h"
#include "kestrel/rt/process.h"

namespace kestrel::datasets {
namespace {

int run_play(const std::vector<std::string>& argv) {
  rt::block_termination_signals();
  cli::Args args(argv, {"loop", "json"});
  if (args.positionals().size() != 1) throw cli::UsageError("expected exactly one dataset folder");
  YAML::Node p;
  p["path"] = args.positionals()[0];
  p["format"] = args.get("format", "auto");
  p["mode"] = args.get("rate", "realtime");
  p["on_error"] = args.get("on-error", "skip");
  p["qos"] = args.get("qos", "sensor");
  p["loop"] = args.flag("loop");
  p["exit_at_end"] = true;
  if (args.has("gt")) p["ground_truth"] = args.get("gt");
  if (args.has("ack-topic")) p["ack_topic"] = args.get("ack-topic");
  if (args.has("ack-type")) p["ack_type"] = args.get("ack-type");
  if (args.has("ack-timeout")) p["ack_timeout_s"] = args.get_double("ack-timeout", 5.0);
  if (args.has("wait-subscribers")) p["wait_for_subscribers"] = args.get_int("wait-subscribers", 0);
  const bool json = args.flag("json");
  args.reject_unknown();

  rt::ContextOptions options;
  options.process_name = "dataset_play";
  rt::Context context(options);
  rt::ComponentHost host(context);
  rt::ComponentSpec spec;
  spec.type = "dataset_player";
  spec.name = "player";
  spec.parameters = Parameters(p, "kestrel dataset play");
  spec.where = "kestrel dataset play";
  host.add(spec);  // InputError (bad dataset or option) -> exit 3
  host.activate_all();
  const int code = host.spin();
  auto* player = dynamic_cast<DatasetPlayerComponent*>(host.component("player"));
  if (player) player->deactivate();  // joins the player thread (shutdown_all repeats it harmlessly)
  const PlayerSummary s = player ? player->summary() : PlayerSummary{};
  host.shutdown_all();
  const double fps = s.seconds > 0 && s.published > 1 ? static_cast<double>(s.published - 1) / s.seconds : 0.0;
  if (json) {
    std::printf("{\"published\": %llu, \"ground_truth\": %llu, \"skipped\": %llu, \"problems\": %llu, "
                "\"ack_timeouts\": %llu, \"late\": %llu, \"seconds\": %.3f, \"frames_per_second\": %.2f, "
                "\"finished\": %s, \"error\": %s, \"exit_code\": %d}\n",
                static_cast<unsigned long long>(s.published), static_cast<unsigned long long>(s.ground_truth),
                static_cast<unsigned long long>(s.skipped), static_cast<unsigned long long>(s.problems),
                static_cast<unsigned long long>(s.ack_timeouts), static_cast<unsigned long long>(s.late), s.seconds,
                fps, s.finished ? "true" : "false", s.error ? "true" : "false", code);
  } else {
    std::printf("published %llu frames (%llu ground-truth poses) in %.2f s = %.1f frames/s; skipped %llu, "
                "problems %llu, ack timeouts %llu%s\n",
                static_cast<unsigned long long>(s.published), static_cast<unsigned long long>(s.ground_truth),
                s.seconds, fps, static_cast<unsigned long long>(s.skipped),
                static_cast<unsigned long long>(s.problems), static_cast<unsigned long long>(s.ack_timeouts),
                s.finished ? "" : " (interrupted)");
    if (!s.first_problem.empty()) std::printf("first problem: %s\n", s.first_problem.c_str());
    if (s.error) std::printf("error: %s\n", s.error_message.c_str());
  }
  std::fflush(stdout);
  return code;
}

}  // namespace
}  // namespace kestrel::datasets

KESTREL_REGISTER_COMMAND("dataset play", "play a EuRoC/KITTI folder on DDS (/stereo/frame, /dataset/ground_truth)",
                         "kestrel dataset play DIR [--format auto|euroc|kitti] [--rate realtime|xN|lockstep|fast]\n"
                         "    [--loop] [--on-error skip|stop] [--gt FILE] [--qos sensor|state|keep_all]\n"
                         "    [--ack-topic T] [--ack-type odometry|planner_status|pose_stamped] [--ack-timeout S]\n"
                         "    [--wait-subscribers N] [--json]\n"
                         "Exits 0 at the end of the dataset, 3 for a bad dataset or when --on-error stop hit a bad frame.",
                         kestrel::datasets::run_play);
