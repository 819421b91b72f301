#include "kestrel/datasets/dataset.h"

#include <stdexcept>

namespace kestrel::datasets {

std::string detect_format(const std::string& dir) {
  if (is_euroc_dir(dir)) return "euroc";
  if (is_kitti_dir(dir)) return "kitti";
  throw InputError(dir, "format",
                   "neither an EuRoC folder (mav0/cam0/data.csv) nor a KITTI odometry folder "
                   "(image_0/, image_1/, times.txt)");
}

std::unique_ptr<StereoSource> open_stereo_source(const std::string& dir, const DatasetOptions& options) {
  const std::string format = options.format == "auto" ? detect_format(dir) : options.format;
  if (format == "euroc") {
    EurocOptions o;
    o.on_error = options.on_error;
    o.ground_truth_path = options.ground_truth_path;
    return std::make_unique<EurocSource>(dir, o);
  }
  if (format == "kitti") {
    KittiOptions o;
    o.on_error = options.on_error;
    o.poses_path = options.ground_truth_path;
    return std::make_unique<KittiSource>(dir, o);
  }
  throw std::invalid_argument("unknown dataset format '" + options.format + "' (auto|euroc|kitti)");
}

std::unique_ptr<StereoSource> open_stereo_source(const Parameters& p) {
  if (!p.has("path")) p.fail("path", "missing (dataset folder)");
  DatasetOptions o;
  const std::string path = p.get_string("path", "");
  o.format = p.get_choice("format", "auto", {"auto", "euroc", "kitti"});
  o.on_error = parse_error_policy(p.get_choice("on_error", "skip", {"skip", "stop"}));
  o.ground_truth_path = p.get_string("ground_truth", "");
  return open_stereo_source(path, o);
}

}  // namespace kestrel::datasets
