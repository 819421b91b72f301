// Opening any supported dataset folder by format name or by looking at its layout.
#pragma once

#include <memory>
#include <string>

#include "kestrel/common/parameters.h"
#include "kestrel/datasets/euroc.h"
#include "kestrel/datasets/kitti.h"
#include "kestrel/datasets/stereo_source.h"

namespace kestrel::datasets {

struct DatasetOptions {
  std::string format = "auto";  ///< "auto", "euroc" or "kitti"
  ErrorPolicy on_error = ErrorPolicy::kSkip;
  /// EuRoC: explicit TUM/EuRoC ground truth; KITTI: explicit poses file. Empty = default search.
  std::string ground_truth_path;
};

/// "euroc" or "kitti" for DIR's layout; throws InputError(dir, "format", ...) when neither.
std::string detect_format(const std::string& dir);

/// Opens DIR; throws InputError for unusable datasets, std::invalid_argument for a bad format name.
std::unique_ptr<StereoSource> open_stereo_source(const std::string& dir, const DatasetOptions& options = {});

/// For component configs: keys `path` (required), `format` (auto|euroc|kitti), `on_error`
/// (skip|stop), `ground_truth` (path). Unknown keys are left for the caller's reject_unknown().
std::unique_ptr<StereoSource> open_stereo_source(const Parameters& parameters);

}  // namespace kestrel::datasets
