#include "kestrel/stereo_sim/image_io.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "kestrel/common/error.h"

namespace kestrel::sim {

namespace {
bool host_little_endian() {
  const uint16_t one = 1;
  uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

void swap_bytes(float* v) {
  uint8_t b[4];
  std::memcpy(b, v, 4);
  std::swap(b[0], b[3]);
  std::swap(b[1], b[2]);
  std::memcpy(v, b, 4);
}
}  // namespace

void write_pfm(const std::string& path, const cv::Mat& image) {
  if (image.type() != CV_32FC1) throw InputError(path, "image", "PFM writer expects a CV_32FC1 image");
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path, "", "cannot open for writing");
  out << "Pf\n" << image.cols << ' ' << image.rows << "\n-1.0\n";
  const bool swap = !host_little_endian();
  std::vector<float> row(static_cast<size_t>(image.cols));
  for (int r = image.rows - 1; r >= 0; --r) {
    std::memcpy(row.data(), image.ptr<float>(r), row.size() * sizeof(float));
    if (swap)
      for (float& v : row) swap_bytes(&v);
    out.write(reinterpret_cast<const char*>(row.data()), static_cast<std::streamsize>(row.size() * sizeof(float)));
  }
  if (!out) throw InputError(path, "", "write failed");
}

cv::Mat read_pfm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot open PFM file");
  std::string magic;
  int w = 0, h = 0;
  double scale = 0;
  in >> magic >> w >> h >> scale;
  if (!in || magic != "Pf") throw InputError(path, "header", "not a single-channel PFM ('Pf') file");
  if (w <= 0 || h <= 0 || w > 100000 || h > 100000) throw InputError(path, "header", "bad image size");
  if (!std::isfinite(scale) || scale == 0.0) throw InputError(path, "header", "bad scale/endianness field");
  in.get();  // the single whitespace after the scale
  cv::Mat img(h, w, CV_32FC1);
  const bool file_le = scale < 0;
  const bool swap = file_le != host_little_endian();
  for (int r = h - 1; r >= 0; --r) {
    in.read(reinterpret_cast<char*>(img.ptr<float>(r)), static_cast<std::streamsize>(w * sizeof(float)));
    if (!in) throw InputError(path, "data", "truncated PFM data");
    if (swap)
      for (int c = 0; c < w; ++c) swap_bytes(img.ptr<float>(r) + c);
  }
  return img;
}

cv::Mat depth_to_mm16(const cv::Mat& depth) {
  cv::Mat out(depth.size(), CV_16UC1);
  for (int r = 0; r < depth.rows; ++r) {
    const float* d = depth.ptr<float>(r);
    uint16_t* o = out.ptr<uint16_t>(r);
    for (int c = 0; c < depth.cols; ++c) {
      const double mm = static_cast<double>(d[c]) * 1000.0;
      o[c] = (std::isfinite(mm) && mm > 0) ? static_cast<uint16_t>(std::min(65535.0, std::round(mm))) : 0;
    }
  }
  return out;
}

cv::Mat depth_false_colour(const cv::Mat& depth, double max_depth) {
  cv::Mat gray(depth.size(), CV_8UC1), mask(depth.size(), CV_8UC1);
  for (int r = 0; r < depth.rows; ++r)
    for (int c = 0; c < depth.cols; ++c) {
      const float d = depth.at<float>(r, c);
      const bool valid = std::isfinite(d) && d > 0;
      mask.at<uint8_t>(r, c) = valid ? 255 : 0;
      // Inverse-depth scale: more colour resolution near the camera.
      const double s = valid ? std::clamp(1.0 - std::sqrt(d / max_depth), 0.0, 1.0) : 0.0;
      gray.at<uint8_t>(r, c) = static_cast<uint8_t>(std::lround(255.0 * s));
    }
  cv::Mat colour;
  cv::applyColorMap(gray, colour, cv::COLORMAP_JET);
  cv::Mat out = cv::Mat::zeros(depth.size(), CV_8UC3);
  colour.copyTo(out, mask);
  return out;
}

void write_png(const std::string& path, const cv::Mat& image, int compression) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, image, {cv::IMWRITE_PNG_COMPRESSION, compression});
  } catch (const cv::Exception& e) {
    throw InputError(path, "", std::string("cannot write PNG: ") + e.what());
  }
  if (!ok) throw InputError(path, "", "cannot write PNG");
}

}  // namespace kestrel::sim
