// Image and disparity file I/O with errors that name the file (kestrel::InputError).
#pragma once

#include <opencv2/core.hpp>

#include <string>

namespace kestrel::stereo {

/// Loads an 8-bit grey image (colour is converted). Throws InputError when the file is
/// missing, unreadable or corrupt.
cv::Mat load_gray(const std::string& path);

/// PFM (Portable Float Map, grey "Pf"): float32 px, rows stored bottom-to-top, little endian
/// (negative scale). NaN disparities are written as +inf (Middlebury convention for
/// "invalid"); reading maps inf back to NaN.
void write_pfm(const std::string& path, const cv::Mat& disparity);
cv::Mat read_pfm(const std::string& path);

/// Colour-mapped visualisation (invalid = black), scaled to [0, max_disparity].
void write_disparity_png(const std::string& path, const cv::Mat& disparity, float max_disparity);

/// Ground-truth disparity as CV_32F px, NaN where unknown (stored value 0 or inf).
/// Format by extension: .pfm (px), .tif/.tiff (float32 px, or 8/16-bit divided by scale),
/// .png/.bmp/.pgm (integer divided by `scale`: Tsukuba x16 -> 16, Aloe -> 1, Cones PNG -> 4).
/// scale <= 0 picks the default: 1 for float formats and for PNG/BMP without a hint,
/// 16 when the file name contains "x16".
cv::Mat load_ground_truth(const std::string& path, double scale = 0.0);

}  // namespace kestrel::stereo
