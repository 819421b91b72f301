// Image files written by the simulator: PFM depth (float32 metres), 16-bit millimetre
// depth PNG, a false-colour depth preview, and checked PNG writing.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace kestrel::sim {

/// Writes a single-channel CV_32FC1 image as PFM ("Pf", little-endian scale -1.0, rows
/// stored bottom-to-top as the PFM spec requires). Throws InputError on I/O failure.
void write_pfm(const std::string& path, const cv::Mat& image);
/// Reads a "Pf" (1 channel) PFM written by any tool, either endianness. Returns CV_32FC1
/// with row 0 = top. Throws InputError naming the file for bad headers or short data.
cv::Mat read_pfm(const std::string& path);
/// Depth (m, CV_32FC1) to CV_16UC1 millimetres; +inf/NaN/<= 0 -> 0 (unknown), clamped at 65535.
cv::Mat depth_to_mm16(const cv::Mat& depth_m);
/// False-colour preview (CV_8UC3, near = warm, far = cold, sky black) for depths in
/// [0, max_depth_m].
cv::Mat depth_false_colour(const cv::Mat& depth_m, double max_depth_m = 30.0);
/// cv::imwrite with an InputError when it fails.
void write_png(const std::string& path, const cv::Mat& image, int compression = 3);

}  // namespace kestrel::sim
