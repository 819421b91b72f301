// Options shared by the sim and bench render commands.
#pragma once

#include <string>
#include <vector>

#include "kestrel/common/cli.h"
#include "kestrel/common/stereo_calibration.h"
#include "kestrel/stereo_sim/renderer.h"

#define KESTREL_SIM_CAMERA_OPTIONS                                                                    \
  "  --calib FILE         stereo calibration YAML (default: 640x480, fx=fy=420, baseline 0.23 m)\n" \
  "  --width W --height H --fov DEG --baseline M   override the default camera model\n"            \
  "  --noise SIGMA        Gaussian pixel noise in grey levels (default 0 = off)\n"                  \
  "  --seed N             noise seed (default 0)\n"                                                 \
  "  --gain G             exposure gain (default 1)\n"                                              \
  "  --rgb                also write rgb8 images\n"                                                 \
  "  --threads N          render threads (default: all cores)\n"

namespace kestrel::sim::cli_common {
StereoCalibration calibration_from_args(const kestrel::cli::Args& args);
RenderOptions render_options_from_args(const kestrel::cli::Args& args);
/// World names from `--worlds a,b,c`, or every shipped world when the option is absent.
std::vector<std::string> world_names_from_args(const kestrel::cli::Args& args);
}  // namespace kestrel::sim::cli_common
