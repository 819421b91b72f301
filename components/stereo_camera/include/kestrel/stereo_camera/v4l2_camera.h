// V4L2 capture for a stereo pair of UVC cameras (two devices) or one side-by-side device
// ([left | right] in one frame, e.g. many USB stereo modules), as a datasets::StereoSource.
//
// Per device: VIDIOC_QUERYCAP (capture + streaming), VIDIOC_S_FMT (width x height, pixel format
// GREY, YUYV or MJPG), VIDIOC_S_PARM (frame rate), optional manual exposure / gain via
// VIDIOC_S_CTRL, mmap streaming with `buffers` buffers (VIDIOC_REQBUFS / QUERYBUF / QBUF /
// STREAMON), frames by poll() + VIDIOC_DQBUF. Buffer time stamps are CLOCK_MONOTONIC when the
// driver says so (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, all UVC drivers since Linux 3.x), else
// the dequeue time on CLOCK_MONOTONIC is used; sample times are therefore ns on the
// host's monotonic clock. Two devices are paired with StereoPairer (thesis 3.4).
//
// Errors: a device that cannot be opened or configured throws kestrel::InputError naming
// the device, e.g. "/dev/video0: device: cannot open /dev/video0: No such file or directory".
// No frame within timeout_ms ends the stream (error() set) under on_error: stop; under skip
// it is logged and retried up to max_timeouts times in a row.
#pragma once

#include <linux/videodev2.h>

#include <memory>
#include <string>
#include <vector>

#include "kestrel/common/parameters.h"
#include "kestrel/datasets/stereo_source.h"
#include "kestrel/stereo_camera/stereo_pairer.h"

namespace kestrel::stereo_camera {

struct V4l2CameraOptions {
  std::string left_device = "/dev/video0";
  std::string right_device = "/dev/video1";  ///< ignored when side_by_side
  bool side_by_side = false;       ///< one device, frame = [left | right], each half width x height
  int width = 640;                 ///< px per camera
  int height = 480;                ///< px
  double fps = 30.0;
  std::string pixel_format = "YUYV";  ///< GREY | YUYV | MJPG (converted to 8-bit mono)
  int exposure_us = -1;            ///< -1 = leave the device's (auto) exposure; else manual, microseconds
  int gain = -1;                   ///< -1 = leave; else V4L2_CID_GAIN value
  int buffers = 4;                 ///< mmap buffers per device
  int timeout_ms = 1000;           ///< max wait for a frame
  int max_timeouts = 5;            ///< skip policy: consecutive timeouts before giving up
  datasets::ErrorPolicy on_error = datasets::ErrorPolicy::kStop;
  StereoPairerOptions pairing;     ///< tolerance default 5 ms; side_by_side needs none
  std::string calibration_path;    ///< calib.yaml (StereoCalibration); empty = size only

  /// Keys: left_device, right_device, side_by_side, width, height, fps, pixel_format,
  /// exposure_us, gain, buffers, timeout_ms, max_timeouts, on_error, pair_tolerance_ms,
  /// reorder_window_ms, right_offset_ms, estimate_offset, calibration. Unknown keys are left
  /// for the caller's reject_unknown().
  static V4l2CameraOptions from_parameters(const Parameters& p);
};

/// FourCC from "GREY", "YUYV", "MJPG"; throws std::invalid_argument otherwise.
uint32_t parse_pixel_format(const std::string& name);

/// Converts one driver buffer to CV_8UC1: GREY (row stride bytes_per_line), YUYV (Y bytes),
/// MJPG (JPEG decode). Throws InputError(source, "frame", ...) for short or undecodable data.
cv::Mat convert_to_mono8(const uint8_t* data, size_t bytes, uint32_t fourcc, int width, int height,
                         int bytes_per_line, const std::string& source);

/// Buffer time stamp in ns on CLOCK_MONOTONIC when the driver flags it monotonic, else `fallback_ns`.
int64_t v4l2_timestamp_ns(const v4l2_buffer& buffer, int64_t fallback_ns);

/// CLOCK_MONOTONIC now, ns.
int64_t monotonic_now_ns();

/// One opened, configured and streaming V4L2 capture device (mmap). Move-only.
class V4l2Device {
 public:
  struct Format {
    int width = 640, height = 480;
    double fps = 30;
    uint32_t fourcc = V4L2_PIX_FMT_YUYV;
    int exposure_us = -1, gain = -1, buffers = 4;
  };
  V4l2Device(const std::string& path, const Format& format);
  ~V4l2Device();
  V4l2Device(const V4l2Device&) = delete;
  V4l2Device& operator=(const V4l2Device&) = delete;

  int fd() const { return fd_; }
  const std::string& path() const { return path_; }
  /// Dequeues one ready frame (call after poll() reported POLLIN); false if none was ready.
  bool dequeue(TimedFrame* out);

 private:
  void xioctl(unsigned long request, void* arg, const char* what);
  void set_control(uint32_t id, int value, const char* field);

  std::string path_;
  Format format_;
  int fd_ = -1;
  int bytes_per_line_ = 0;
  bool streaming_ = false;
  std::vector<std::pair<void*, size_t>> buffers_;
};

class V4l2StereoCamera : public datasets::StereoSource {
 public:
  /// Opens and starts the device(s); throws InputError naming the device on failure.
  explicit V4l2StereoCamera(const V4l2CameraOptions& options);
  ~V4l2StereoCamera() override;

  std::string format() const override { return "v4l2"; }
  const StereoCalibration& calibration() const override { return calibration_; }
  std::optional<datasets::StereoSample> next() override;
  const datasets::SourceStats& stats() const override { return stats_; }
  const std::optional<InputError>& error() const override { return error_; }
  const PairerStats& pairer_stats() const { return pairer_.stats(); }

 private:
  V4l2CameraOptions options_;
  StereoCalibration calibration_;
  std::unique_ptr<V4l2Device> left_, right_;
  StereoPairer pairer_;
  datasets::SourceStats stats_;
  std::optional<InputError> error_;
  int64_t sequence_ = 0;
  int consecutive_timeouts_ = 0;
};

/// Splits a side-by-side frame [left | right] into its halves (shallow ROIs).
std::pair<cv::Mat, cv::Mat> split_side_by_side(const cv::Mat& frame);

}  // namespace kestrel::stereo_camera
