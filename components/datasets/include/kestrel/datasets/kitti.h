// KITTI odometry sequence reader (grayscale pair image_0 = left, image_1 = right).
//
// Layout of DIR (e.g. dataset/sequences/00):
//   image_0/000000.png ...   left images, 8-bit gray, rectified
//   image_1/000000.png ...   right images
//   times.txt                one time stamp per frame, seconds from sequence start
//   calib.txt                rows "P0: 12 numbers" .. "P3:" (3x4 row-major projections, px);
//                            P0/P1 are the rectified left/right gray cameras, so
//                            fx = P0[0], fy = P0[5], cx = P0[2], cy = P0[6],
//                            baseline = -(P1[3] - P0[3]) / P1[0] (metres, ~0.54 m on KITTI)
//   poses: Options::poses_path, else DIR/poses.txt, DIR/poses/<name>.txt or
//          DIR/../../poses/<name>.txt (<name> = folder name of DIR, the official layout).
//          Row i is the 3x4 pose of the left camera at frame i in the frame of camera 0 at
//          frame 0 (T_world_left); its time is times.txt line i.
// The calibration is rectified (rectified = true, has_raw = false); width/height come from
// the first left image.
#pragma once

#include <memory>
#include <string>

#include "kestrel/datasets/stereo_source.h"

namespace kestrel::datasets {

struct KittiOptions {
  ErrorPolicy on_error = ErrorPolicy::kSkip;
  std::string poses_path;  ///< explicit poses file (KITTI format); empty = search as above
};

/// Parses calib.txt into a rectified StereoCalibration (width/height left at 0 until known).
/// Throws InputError naming the file, row and field.
StereoCalibration parse_kitti_calib(const std::string& calib_txt_path);

/// True when DIR has image_0/, image_1/ and times.txt.
bool is_kitti_dir(const std::string& dir);

class KittiSource : public StereoSource {
 public:
  KittiSource(const std::string& dir, const KittiOptions& options = {});
  ~KittiSource() override;

  std::string format() const override { return "kitti"; }
  const StereoCalibration& calibration() const override;
  std::optional<StereoSample> next() override;
  size_t size_hint() const override;
  const Trajectory& ground_truth() const override;
  const SourceStats& stats() const override;
  const std::optional<InputError>& error() const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kestrel::datasets
