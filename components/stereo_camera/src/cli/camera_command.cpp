// kestrel camera capture: record paired frames from the V4L2 stereo camera.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "kestrel/common/cli.h"
#include "kestrel/common/progress.h"
#include "kestrel/datasets/euroc_writer.h"
#include "kestrel/stereo_camera/v4l2_camera.h"

namespace {

using kestrel::stereo_camera::V4l2CameraOptions;

int run_capture(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json", "side-by-side", "raw-pairs"});
  const bool as_json = args.flag("json");
  V4l2CameraOptions o;
  if (args.has("config")) {
    const kestrel::Parameters p = kestrel::Parameters::from_file(args.get("config"));
    o = V4l2CameraOptions::from_parameters(p);
    p.reject_unknown();
  }
  o.left_device = args.get("left", o.left_device);
  o.right_device = args.get("right", o.right_device);
  if (args.flag("side-by-side")) o.side_by_side = true;
  o.width = static_cast<int>(args.get_int("width", o.width));
  o.height = static_cast<int>(args.get_int("height", o.height));
  o.fps = args.get_double("fps", o.fps);
  o.pixel_format = args.get("pixel-format", o.pixel_format);
  o.calibration_path = args.get("calibration", o.calibration_path);
  const bool raw_pairs = args.flag("raw-pairs");
  const long frames = args.get_int("frames", 100);
  const std::string out = args.require("out");
  args.reject_unknown();
  if (frames < 1) throw kestrel::cli::UsageError("--frames must be >= 1");
  if (o.width < 1 || o.height < 1 || !(o.fps > 0)) throw kestrel::cli::UsageError("width, height and fps must be > 0");
  if (!raw_pairs && o.calibration_path.empty())
    throw kestrel::cli::UsageError("an EuRoC sequence needs --calibration calib.yaml (or use --raw-pairs for "
                                   "calibration images)");

  kestrel::stereo_camera::V4l2StereoCamera camera(o);
  std::unique_ptr<kestrel::datasets::EurocWriter> writer;
  if (!raw_pairs) writer = std::make_unique<kestrel::datasets::EurocWriter>(out, camera.calibration(),
                                                                            Eigen::Isometry3d::Identity(), o.fps);
  kestrel::Progress progress("camera capture", static_cast<size_t>(frames), as_json);
  long written = 0;
  while (written < frames) {
    auto sample = camera.next();
    if (!sample) break;
    if (writer) {
      writer->write(*sample);
    } else {
      char name[64];
      std::snprintf(name, sizeof(name), "%02ld.png", written + 1);
      for (const auto& [prefix, image] : {std::pair{"left", &sample->left}, std::pair{"right", &sample->right}}) {
        const std::string path = out + "/" + prefix + name;
        if (!cv::imwrite(path, *image)) throw kestrel::InputError(path, "image", "cannot write PNG");
      }
    }
    progress.update(static_cast<size_t>(++written));
  }
  progress.finish();
  if (writer) writer->close();
  const auto& ps = camera.pairer_stats();
  nlohmann::json j = {{"out", out},
                      {"pairs_written", written},
                      {"left_frames", ps.pushed_left},
                      {"right_frames", ps.pushed_right},
                      {"dropped_left", ps.dropped_left},
                      {"dropped_right", ps.dropped_right},
                      {"max_abs_dt_ms", ps.max_abs_dt_ns * 1e-6},
                      {"mean_abs_dt_ms", ps.mean_abs_dt_ns * 1e-6},
                      {"offset_ms", ps.offset_ns * 1e-6}};
  if (as_json) std::cout << j.dump(2) << "\n";
  else
    std::printf("wrote %ld pairs to %s; frames left %zu right %zu, dropped %zu / %zu, |dt| mean %.3f max %.3f ms\n",
                written, out.c_str(), ps.pushed_left, ps.pushed_right, ps.dropped_left, ps.dropped_right,
                ps.mean_abs_dt_ns * 1e-6, ps.max_abs_dt_ns * 1e-6);
  if (camera.error()) throw *camera.error();
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND(
    "camera capture", "record time-paired frames from the V4L2 stereo camera (EuRoC layout or raw pairs)",
    "kestrel camera capture --out DIR [--config camera.yaml] [--left /dev/video0] [--right /dev/video1]\n"
    "                       [--side-by-side] [--width 640] [--height 480] [--fps 30] [--pixel-format YUYV]\n"
    "                       [--calibration calib.yaml | --raw-pairs] [--frames 100] [--json]\n"
    "  EuRoC mode (needs --calibration) writes DIR/mav0/...; --raw-pairs writes DIR/leftNN.png, rightNN.png\n"
    "  for `kestrel calibrate stereo`. camera.yaml keys: see docs/datasets.md (V4l2CameraOptions).",
    run_capture);
