// Internal: the part shared by file-based readers — an index of (time, left file, right file)
// entries, deferred per-frame problems, the error policy and image decoding.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "kestrel/datasets/stereo_source.h"

namespace kestrel::datasets::detail {

struct FrameEntry {
  int64_t t_ns = 0;
  std::string left_path;
  std::string right_path;
  /// Set for an entry that stands for a problem found while indexing (malformed row,
  /// missing image); it is reported when the stream reaches time t_ns.
  std::optional<InputError> problem;
};

class IndexedStream {
 public:
  IndexedStream(ErrorPolicy policy, std::string log_tag) : policy_(policy), tag_(std::move(log_tag)) {}

  /// Sorts entries by time (problems after the frame with the same time).
  void finalize();
  /// Entries that are frames (not problems): what a clean run delivers.
  size_t readable_frames() const;
  /// Decodes the next pair, applying the error policy.
  std::optional<StereoSample> next();

  std::vector<FrameEntry> entries;
  SourceStats stats;
  std::optional<InputError> error;
  int expected_width = 0;   ///< 0 = take the first image's size
  int expected_height = 0;

 private:
  bool handle_problem(const InputError& problem);  ///< true = continue with the next entry

  ErrorPolicy policy_;
  std::string tag_;
  size_t cursor_ = 0;
  int64_t sequence_ = 0;
  bool ended_ = false;
};

/// Reads an image file as CV_8UC1 (colour is converted to gray). Throws InputError naming
/// the file for a missing, empty, corrupt/truncated or wrongly sized image. Expected size 0 = any.
cv::Mat read_mono8(const std::string& path, int expected_width, int expected_height);

/// Mutual-nearest pairing of two ascending time stamp lists within `tolerance_ns`;
/// returns index pairs (i into a, j into b) in ascending time.
std::vector<std::pair<size_t, size_t>> pair_nearest(const std::vector<int64_t>& a,
                                                    const std::vector<int64_t>& b, int64_t tolerance_ns);

bool file_exists(const std::string& path);
bool dir_exists(const std::string& path);
std::string join_path(const std::string& a, const std::string& b);

}  // namespace kestrel::datasets::detail
