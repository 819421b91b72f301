// PNG plot of a trajectory against ground truth, drawn with OpenCV: a top view (x-y of the
// world frame, equal axis scale) and x, y, z versus time, ground truth grey, estimate coloured.
#pragma once

#include <string>

#include "kestrel/common/trajectory_io.h"

namespace kestrel::evaluation {

struct PlotOptions {
  int width = 1400;   ///< pixels
  int height = 700;   ///< pixels
  std::string title;  ///< drawn at the top (e.g. "ATE rmse 0.12 m")
};

/// Writes a PNG. `est` may be empty (ground truth only). Throws kestrel::InputError if the
/// file cannot be written, std::invalid_argument if `ref` is empty.
void plot_trajectories(const std::string& png_path, const Trajectory& ref, const Trajectory& est,
                       const PlotOptions& options = {});

}  // namespace kestrel::evaluation
