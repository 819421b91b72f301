// Stereo calibration from chessboard image pairs (OpenCV findChessboardCorners +
// cornerSubPix + calibrateCamera/stereoCalibrate + stereoRectify).
#pragma once

#include <string>
#include <vector>

#include "kestrel/common/stereo_calibration.h"

namespace kestrel::stereo {

struct ChessboardCalibrationOptions {
  int board_cols = 9;          ///< inner corners per row
  int board_rows = 6;          ///< inner corners per column
  double square_m = 0.025;     ///< square edge, metres
  double rectify_alpha = 0.0;  ///< stereoRectify alpha: 0 = only valid pixels, 1 = all pixels
};

struct ChessboardCalibrationResult {
  StereoCalibration calibration;  ///< has_raw = true, rectified = false, plus rectified fx.. baseline
  double rms_px = 0;              ///< stereoCalibrate RMS reprojection error
  double epipolar_error_px = 0;   ///< mean |y_l - y_r| of the rectified corners
  std::vector<std::string> used_pairs;      ///< "left|right"
  std::vector<std::string> rejected_pairs;  ///< "left|right: reason"
};

/// Calibrates from pairs left[i]/right[i]. Pairs where the board is not found in both images
/// are rejected (listed); throws InputError for unreadable images, size mismatch or fewer
/// than 3 usable pairs.
ChessboardCalibrationResult calibrate_stereo(const std::vector<std::string>& left,
                                             const std::vector<std::string>& right,
                                             const ChessboardCalibrationOptions& options);

/// Files matching a glob pattern, sorted. Empty when none match.
std::vector<std::string> glob_sorted(const std::string& pattern);

}  // namespace kestrel::stereo
