#include "indexed_stream.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "kestrel/common/log.h"

namespace kestrel::datasets {

ErrorPolicy parse_error_policy(const std::string& text) {
  if (text == "skip") return ErrorPolicy::kSkip;
  if (text == "stop") return ErrorPolicy::kStop;
  throw std::invalid_argument("unknown on_error policy '" + text + "' (skip|stop)");
}

const char* to_string(ErrorPolicy policy) { return policy == ErrorPolicy::kSkip ? "skip" : "stop"; }

namespace detail {

bool file_exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

bool dir_exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::string join_path(const std::string& a, const std::string& b) {
  if (a.empty()) return b;
  return a.back() == '/' ? a + b : a + "/" + b;
}

cv::Mat read_mono8(const std::string& path, int expected_width, int expected_height) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "image", std::string("cannot open: ") + std::strerror(errno));
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size <= 0) throw InputError(path, "image", "empty file");
  in.seekg(0, std::ios::beg);
  std::vector<unsigned char> bytes(static_cast<size_t>(size));
  if (!in.read(reinterpret_cast<char*>(bytes.data()), size))
    throw InputError(path, "image", std::string("read error: ") + std::strerror(errno));
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw InputError(path, "image", std::string("cannot decode: ") + e.what());
  }
  if (decoded.empty())
    throw InputError(path, "image", "cannot decode image (corrupt, truncated or unknown format, " +
                                        std::to_string(bytes.size()) + " bytes)");
  if (decoded.depth() != CV_8U)
    throw InputError(path, "image", "expected an 8-bit image, got depth code " + std::to_string(decoded.depth()));
  cv::Mat gray;
  if (decoded.channels() == 1) gray = decoded;
  else if (decoded.channels() == 3) cv::cvtColor(decoded, gray, cv::COLOR_BGR2GRAY);
  else if (decoded.channels() == 4) cv::cvtColor(decoded, gray, cv::COLOR_BGRA2GRAY);
  else throw InputError(path, "image", "unsupported channel count " + std::to_string(decoded.channels()));
  if ((expected_width > 0 && gray.cols != expected_width) || (expected_height > 0 && gray.rows != expected_height))
    throw InputError(path, "resolution",
                     "image is " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                         ", calibration says " + std::to_string(expected_width) + "x" +
                         std::to_string(expected_height));
  return gray;
}

std::vector<std::pair<size_t, size_t>> pair_nearest(const std::vector<int64_t>& a,
                                                    const std::vector<int64_t>& b, int64_t tolerance_ns) {
  // nearest[j] in the other list, found by a merge walk over the sorted lists.
  auto nearest = [](const std::vector<int64_t>& from, const std::vector<int64_t>& to) {
    std::vector<size_t> out(from.size(), 0);
    size_t k = 0;
    for (size_t i = 0; i < from.size(); ++i) {
      while (k + 1 < to.size() && std::llabs(to[k + 1] - from[i]) <= std::llabs(to[k] - from[i])) ++k;
      out[i] = k;
    }
    return out;
  };
  std::vector<std::pair<size_t, size_t>> pairs;
  if (a.empty() || b.empty()) return pairs;
  const auto a_to_b = nearest(a, b);
  const auto b_to_a = nearest(b, a);
  for (size_t i = 0; i < a.size(); ++i) {
    const size_t j = a_to_b[i];
    if (b_to_a[j] == i && std::llabs(a[i] - b[j]) <= tolerance_ns) pairs.emplace_back(i, j);
  }
  return pairs;
}

void IndexedStream::finalize() {
  std::stable_sort(entries.begin(), entries.end(), [](const FrameEntry& x, const FrameEntry& y) {
    if (x.t_ns != y.t_ns) return x.t_ns < y.t_ns;
    return !x.problem && y.problem;
  });
  bool first = true;
  for (const auto& e : entries) {
    if (e.problem) continue;
    if (first) stats.first_t_ns = e.t_ns;
    stats.last_t_ns = e.t_ns;
    first = false;
  }
}

size_t IndexedStream::readable_frames() const {
  return static_cast<size_t>(
      std::count_if(entries.begin(), entries.end(), [](const FrameEntry& e) { return !e.problem; }));
}

bool IndexedStream::handle_problem(const InputError& problem) {
  stats.problems.emplace_back(problem.what());
  if (policy_ == ErrorPolicy::kStop) {
    error = problem;
    ended_ = true;
    KLOG_ERROR(tag_, problem.what() << " (on_error: stop, stream ended after " << stats.delivered << " frames)");
    return false;
  }
  ++stats.skipped;
  KLOG_WARN(tag_, problem.what() << " (on_error: skip)");
  return true;
}

std::optional<StereoSample> IndexedStream::next() {
  while (!ended_ && cursor_ < entries.size()) {
    const FrameEntry& entry = entries[cursor_++];
    if (entry.problem) {
      if (!handle_problem(*entry.problem)) return std::nullopt;
      continue;
    }
    try {
      StereoSample sample;
      sample.t_ns = entry.t_ns;
      sample.left = read_mono8(entry.left_path, expected_width, expected_height);
      sample.right = read_mono8(entry.right_path, sample.left.cols, sample.left.rows);
      if (expected_width == 0) {
        expected_width = sample.left.cols;
        expected_height = sample.left.rows;
      }
      sample.sequence = sequence_++;
      ++stats.delivered;
      return sample;
    } catch (const InputError& e) {
      if (!handle_problem(e)) return std::nullopt;
    }
  }
  ended_ = true;
  return std::nullopt;
}

}  // namespace detail
}  // namespace kestrel::datasets
