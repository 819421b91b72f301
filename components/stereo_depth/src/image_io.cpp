#include "kestrel/stereo_depth/image_io.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "kestrel/common/error.h"

namespace kestrel::stereo {
namespace {

std::string lower_ext(const std::string& path) {
  const auto dot = path.find_last_of('.');
  std::string e = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (auto& ch : e) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return e;
}

bool file_exists(const std::string& path) { return std::ifstream(path, std::ios::binary).good(); }

cv::Mat imread_checked(const std::string& path, int flags) {
  if (!file_exists(path)) throw InputError(path, "", "cannot open image file");
  cv::Mat img;
  try {
    img = cv::imread(path, flags);
  } catch (const cv::Exception& e) {
    throw InputError(path, "", std::string("cannot decode image: ") + e.what());
  }
  if (img.empty()) throw InputError(path, "", "cannot decode image (corrupt or unsupported format)");
  return img;
}

}  // namespace

cv::Mat load_gray(const std::string& path) {
  cv::Mat img = imread_checked(path, cv::IMREAD_UNCHANGED);
  if (img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 256.0);
  if (img.depth() != CV_8U) throw InputError(path, "", "expected an 8-bit image");
  if (img.channels() == 3) cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  else if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2GRAY);
  else if (img.channels() != 1) throw InputError(path, "", "unsupported channel count");
  return img;
}

void write_pfm(const std::string& path, const cv::Mat& disparity) {
  CV_Assert(disparity.type() == CV_32F);
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path, "", "cannot write PFM file");
  out << "Pf\n" << disparity.cols << " " << disparity.rows << "\n-1.0\n";
  std::vector<float> row(disparity.cols);
  for (int y = disparity.rows - 1; y >= 0; --y) {
    const float* s = disparity.ptr<float>(y);
    for (int x = 0; x < disparity.cols; ++x)
      row[x] = std::isnan(s[x]) ? std::numeric_limits<float>::infinity() : s[x];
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
  in >> magic;
  if (magic != "Pf" && magic != "PF") throw InputError(path, "header", "not a PFM file (magic '" + magic + "')");
  if (!(in >> w >> h >> scale) || w <= 0 || h <= 0 || w > 100000 || h > 100000 || scale == 0 || !std::isfinite(scale))
    throw InputError(path, "header", "malformed PFM size/scale line");
  in.get();  // single whitespace after the scale
  const int channels = magic == "PF" ? 3 : 1;
  const bool little = scale < 0;
  std::vector<float> buf(static_cast<size_t>(w) * channels);
  cv::Mat out(h, w, CV_32F);
  for (int y = h - 1; y >= 0; --y) {
    in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size() * sizeof(float)));
    if (!in) throw InputError(path, "data", "truncated PFM (row " + std::to_string(h - 1 - y) + " of " + std::to_string(h) + ")");
    float* d = out.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      uint32_t bits;
      std::memcpy(&bits, &buf[static_cast<size_t>(x) * channels], 4);
      if (!little) bits = __builtin_bswap32(bits);
      float v;
      std::memcpy(&v, &bits, 4);
      d[x] = std::isfinite(v) ? v : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return out;
}

void write_disparity_png(const std::string& path, const cv::Mat& disparity, float max_disparity) {
  cv::Mat gray(disparity.size(), CV_8U);
  cv::Mat invalid(disparity.size(), CV_8U);
  for (int y = 0; y < disparity.rows; ++y)
    for (int x = 0; x < disparity.cols; ++x) {
      const float d = disparity.at<float>(y, x);
      invalid.at<uint8_t>(y, x) = std::isfinite(d) ? 0 : 255;
      gray.at<uint8_t>(y, x) =
          std::isfinite(d) ? cv::saturate_cast<uint8_t>(255.0f * std::max(0.0f, d) / max_disparity) : 0;
    }
  cv::Mat color;
  cv::applyColorMap(gray, color, cv::COLORMAP_JET);
  color.setTo(cv::Scalar(0, 0, 0), invalid);
  if (!cv::imwrite(path, color)) throw InputError(path, "", "cannot write PNG");
}

cv::Mat load_ground_truth(const std::string& path, double scale) {
  const std::string ext = lower_ext(path);
  cv::Mat gt;
  if (ext == "pfm") {
    gt = read_pfm(path);
  } else {
    cv::Mat raw = imread_checked(path, cv::IMREAD_UNCHANGED);
    if (raw.channels() == 3) cv::cvtColor(raw, raw, cv::COLOR_BGR2GRAY);
    if (raw.channels() != 1) throw InputError(path, "", "ground truth must be single-channel");
    if (scale <= 0) {
      if (raw.depth() == CV_32F || raw.depth() == CV_64F) scale = 1.0;
      else scale = path.find("x16") != std::string::npos ? 16.0 : 1.0;
    }
    raw.convertTo(gt, CV_32F, 1.0 / scale);
  }
  for (int y = 0; y < gt.rows; ++y) {
    float* d = gt.ptr<float>(y);
    for (int x = 0; x < gt.cols; ++x)
      if (!std::isfinite(d[x]) || d[x] <= 0.0f) d[x] = std::numeric_limits<float>::quiet_NaN();
  }
  return gt;
}

}  // namespace kestrel::stereo
