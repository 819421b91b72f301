#include "kestrel/stereo_camera/v4l2_camera.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "kestrel/common/log.h"

namespace kestrel::stereo_camera {
namespace {

std::string errno_text() { return std::strerror(errno); }

std::string fourcc_text(uint32_t f) {
  return {static_cast<char>(f & 0xff), static_cast<char>((f >> 8) & 0xff), static_cast<char>((f >> 16) & 0xff),
          static_cast<char>((f >> 24) & 0xff)};
}

}  // namespace

uint32_t parse_pixel_format(const std::string& name) {
  if (name == "GREY") return V4L2_PIX_FMT_GREY;
  if (name == "YUYV") return V4L2_PIX_FMT_YUYV;
  if (name == "MJPG") return V4L2_PIX_FMT_MJPEG;
  throw std::invalid_argument("unsupported pixel format '" + name + "' (GREY|YUYV|MJPG)");
}

int64_t monotonic_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

int64_t v4l2_timestamp_ns(const v4l2_buffer& buffer, int64_t fallback_ns) {
  if ((buffer.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) return fallback_ns;
  if (buffer.timestamp.tv_sec == 0 && buffer.timestamp.tv_usec == 0) return fallback_ns;
  return static_cast<int64_t>(buffer.timestamp.tv_sec) * 1'000'000'000 +
         static_cast<int64_t>(buffer.timestamp.tv_usec) * 1'000;
}

cv::Mat convert_to_mono8(const uint8_t* data, size_t bytes, uint32_t fourcc, int width, int height,
                         int bytes_per_line, const std::string& source) {
  if (width <= 0 || height <= 0) throw InputError(source, "frame", "invalid frame size");
  if (fourcc == V4L2_PIX_FMT_GREY || fourcc == V4L2_PIX_FMT_YUYV) {
    const int pixel_bytes = fourcc == V4L2_PIX_FMT_GREY ? 1 : 2;
    const int stride = bytes_per_line > 0 ? bytes_per_line : width * pixel_bytes;
    if (stride < width * pixel_bytes || bytes < static_cast<size_t>(stride) * (height - 1) + width * pixel_bytes)
      throw InputError(source, "frame", "short frame: " + std::to_string(bytes) + " bytes for " +
                                            std::to_string(width) + "x" + std::to_string(height) + " " +
                                            fourcc_text(fourcc));
    cv::Mat out(height, width, CV_8UC1);
    for (int y = 0; y < height; ++y) {
      const uint8_t* row = data + static_cast<size_t>(y) * stride;
      uint8_t* dst = out.ptr<uint8_t>(y);
      if (pixel_bytes == 1) {
        std::memcpy(dst, row, static_cast<size_t>(width));
      } else {
        for (int x = 0; x < width; ++x) dst[x] = row[2 * x];  // Y0 U Y1 V: luma at even bytes
      }
    }
    return out;
  }
  if (fourcc == V4L2_PIX_FMT_MJPEG) {
    if (bytes == 0) throw InputError(source, "frame", "empty MJPG frame");
    const cv::Mat encoded(1, static_cast<int>(bytes), CV_8UC1, const_cast<uint8_t*>(data));
    cv::Mat gray = cv::imdecode(encoded, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) throw InputError(source, "frame", "cannot decode MJPG frame (" + std::to_string(bytes) + " bytes)");
    if (gray.cols != width || gray.rows != height)
      throw InputError(source, "frame", "MJPG frame is " + std::to_string(gray.cols) + "x" +
                                            std::to_string(gray.rows) + ", expected " + std::to_string(width) + "x" +
                                            std::to_string(height));
    return gray;
  }
  throw InputError(source, "pixel_format", "unsupported pixel format " + fourcc_text(fourcc));
}

std::pair<cv::Mat, cv::Mat> split_side_by_side(const cv::Mat& frame) {
  const int half = frame.cols / 2;
  return {frame.colRange(0, half), frame.colRange(half, 2 * half)};
}

V4l2CameraOptions V4l2CameraOptions::from_parameters(const Parameters& p) {
  V4l2CameraOptions o;
  o.left_device = p.get_string("left_device", o.left_device);
  o.right_device = p.get_string("right_device", o.right_device);
  o.side_by_side = p.get_bool("side_by_side", o.side_by_side);
  o.width = static_cast<int>(p.get_int("width", o.width, 1, 16384));
  o.height = static_cast<int>(p.get_int("height", o.height, 1, 16384));
  o.fps = p.get_double("fps", o.fps, 0.1, 1000);
  o.pixel_format = p.get_choice("pixel_format", o.pixel_format, {"GREY", "YUYV", "MJPG"});
  o.exposure_us = static_cast<int>(p.get_int("exposure_us", o.exposure_us, -1, 10'000'000));
  o.gain = static_cast<int>(p.get_int("gain", o.gain, -1, 1'000'000));
  o.buffers = static_cast<int>(p.get_int("buffers", o.buffers, 2, 32));
  o.timeout_ms = static_cast<int>(p.get_int("timeout_ms", o.timeout_ms, 1, 600'000));
  o.max_timeouts = static_cast<int>(p.get_int("max_timeouts", o.max_timeouts, 1, 1'000'000));
  o.on_error = datasets::parse_error_policy(p.get_choice("on_error", "stop", {"skip", "stop"}));
  o.pairing.tolerance_ns = static_cast<int64_t>(std::llround(p.get_double("pair_tolerance_ms", 5.0, 0, 1000) * 1e6));
  o.pairing.reorder_window_ns =
      static_cast<int64_t>(std::llround(p.get_double("reorder_window_ms", 0.0, 0, 1000) * 1e6));
  o.pairing.right_offset_ns =
      static_cast<int64_t>(std::llround(p.get_double("right_offset_ms", 0.0, -1e6, 1e6) * 1e6));
  o.pairing.estimate_offset = p.get_bool("estimate_offset", false);
  o.calibration_path = p.get_string("calibration", "");
  return o;
}

// ---------------------------------------------------------------------------------------

void V4l2Device::xioctl(unsigned long request, void* arg, const char* what) {
  int r;
  do {
    r = ::ioctl(fd_, request, arg);
  } while (r == -1 && errno == EINTR);
  if (r == -1) throw InputError(path_, "device", std::string(what) + " failed: " + errno_text());
}

void V4l2Device::set_control(uint32_t id, int value, const char* field) {
  v4l2_control ctrl{};
  ctrl.id = id;
  ctrl.value = value;
  if (::ioctl(fd_, VIDIOC_S_CTRL, &ctrl) == -1)
    throw InputError(path_, field, "VIDIOC_S_CTRL(" + std::to_string(value) + ") failed: " + errno_text());
}

V4l2Device::V4l2Device(const std::string& path, const Format& format) : path_(path), format_(format) {
  fd_ = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw InputError(path, "device", "cannot open " + path + ": " + errno_text());
  try {
    v4l2_capability cap{};
    if (::ioctl(fd_, VIDIOC_QUERYCAP, &cap) == -1)
      throw InputError(path, "device", "not a V4L2 device (VIDIOC_QUERYCAP: " + errno_text() + ")");
    const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) throw InputError(path, "device", "not a video capture device");
    if (!(caps & V4L2_CAP_STREAMING)) throw InputError(path, "device", "does not support streaming I/O");

    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<uint32_t>(format.width);
    fmt.fmt.pix.height = static_cast<uint32_t>(format.height);
    fmt.fmt.pix.pixelformat = format.fourcc;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    xioctl(VIDIOC_S_FMT, &fmt, "VIDIOC_S_FMT");
    if (fmt.fmt.pix.pixelformat != format.fourcc)
      throw InputError(path, "pixel_format", "device does not offer " + fourcc_text(format.fourcc) + " (offers " +
                                                 fourcc_text(fmt.fmt.pix.pixelformat) + "; see v4l2-ctl --list-formats-ext)");
    if (static_cast<int>(fmt.fmt.pix.width) != format.width || static_cast<int>(fmt.fmt.pix.height) != format.height)
      throw InputError(path, "width", "device adjusted " + std::to_string(format.width) + "x" +
                                          std::to_string(format.height) + " to " + std::to_string(fmt.fmt.pix.width) +
                                          "x" + std::to_string(fmt.fmt.pix.height));
    bytes_per_line_ = static_cast<int>(fmt.fmt.pix.bytesperline);

    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(std::lround(format.fps * 1000));
    if (::ioctl(fd_, VIDIOC_S_PARM, &parm) == -1)
      KLOG_WARN("v4l2", path << ": cannot set frame rate " << format.fps << " fps: " << errno_text());

    if (format.exposure_us >= 0) {
      set_control(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, "exposure_us");
      set_control(V4L2_CID_EXPOSURE_ABSOLUTE, std::max(1, format.exposure_us / 100), "exposure_us");  // 100 us units
    }
    if (format.gain >= 0) set_control(V4L2_CID_GAIN, format.gain, "gain");

    v4l2_requestbuffers req{};
    req.count = static_cast<uint32_t>(format.buffers);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    xioctl(VIDIOC_REQBUFS, &req, "VIDIOC_REQBUFS");
    if (req.count < 2) throw InputError(path, "buffers", "driver granted only " + std::to_string(req.count) + " buffers");
    for (uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      buf.index = i;
      xioctl(VIDIOC_QUERYBUF, &buf, "VIDIOC_QUERYBUF");
      void* mem = ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, buf.m.offset);
      if (mem == MAP_FAILED) throw InputError(path, "buffers", "mmap failed: " + errno_text());
      buffers_.emplace_back(mem, buf.length);
      xioctl(VIDIOC_QBUF, &buf, "VIDIOC_QBUF");
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(VIDIOC_STREAMON, &type, "VIDIOC_STREAMON");
    streaming_ = true;
  } catch (...) {
    for (auto& [mem, len] : buffers_) ::munmap(mem, len);
    ::close(fd_);
    throw;
  }
}

V4l2Device::~V4l2Device() {
  if (streaming_) {
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    ::ioctl(fd_, VIDIOC_STREAMOFF, &type);
  }
  for (auto& [mem, len] : buffers_) ::munmap(mem, len);
  if (fd_ >= 0) ::close(fd_);
}

bool V4l2Device::dequeue(TimedFrame* out) {
  v4l2_buffer buf{};
  buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buf.memory = V4L2_MEMORY_MMAP;
  if (::ioctl(fd_, VIDIOC_DQBUF, &buf) == -1) {
    if (errno == EAGAIN || errno == EINTR) return false;
    throw InputError(path_, "device", "VIDIOC_DQBUF failed: " + errno_text());
  }
  const int64_t now = monotonic_now_ns();
  // Requeue the buffer whatever happens to its contents.
  struct Requeue {
    int fd;
    v4l2_buffer* b;
    ~Requeue() { ::ioctl(fd, VIDIOC_QBUF, b); }
  } requeue{fd_, &buf};
  if (buf.index >= buffers_.size()) throw InputError(path_, "device", "driver returned an unknown buffer index");
  if (buf.flags & V4L2_BUF_FLAG_ERROR) throw InputError(path_, "frame", "driver flagged the frame as corrupt");
  out->t_ns = v4l2_timestamp_ns(buf, now);
  out->sequence = buf.sequence;
  out->image = convert_to_mono8(static_cast<const uint8_t*>(buffers_[buf.index].first), buf.bytesused, format_.fourcc,
                                format_.width, format_.height, bytes_per_line_, path_);
  return true;
}

// ---------------------------------------------------------------------------------------

V4l2StereoCamera::V4l2StereoCamera(const V4l2CameraOptions& options) : options_(options), pairer_(options.pairing) {
  if (!options_.calibration_path.empty()) {
    calibration_ = StereoCalibration::load(options_.calibration_path);
    if (calibration_.width != options_.width || calibration_.height != options_.height)
      throw InputError(options_.calibration_path, "width",
                       "calibration is " + std::to_string(calibration_.width) + "x" +
                           std::to_string(calibration_.height) + ", camera configured for " +
                           std::to_string(options_.width) + "x" + std::to_string(options_.height));
  } else {
    calibration_.width = options_.width;
    calibration_.height = options_.height;
  }
  V4l2Device::Format f;
  f.width = options_.side_by_side ? 2 * options_.width : options_.width;
  f.height = options_.height;
  f.fps = options_.fps;
  try {
    f.fourcc = parse_pixel_format(options_.pixel_format);
  } catch (const std::invalid_argument& e) {
    throw InputError(options_.left_device, "pixel_format", e.what());
  }
  f.exposure_us = options_.exposure_us;
  f.gain = options_.gain;
  f.buffers = options_.buffers;
  left_ = std::make_unique<V4l2Device>(options_.left_device, f);
  if (!options_.side_by_side) right_ = std::make_unique<V4l2Device>(options_.right_device, f);
}

V4l2StereoCamera::~V4l2StereoCamera() = default;

std::optional<datasets::StereoSample> V4l2StereoCamera::next() {
  auto fail = [&](const InputError& e) -> bool {
    stats_.problems.emplace_back(e.what());
    if (options_.on_error == datasets::ErrorPolicy::kStop) {
      error_ = e;
      return false;
    }
    ++stats_.skipped;
    KLOG_WARN("v4l2", e.what() << " (on_error: skip)");
    return true;
  };
  while (!error_) {
    if (auto pair = pairer_.pop()) {
      datasets::StereoSample s;
      s.t_ns = pair->t_ns;
      s.left = std::move(pair->left.image);
      s.right = std::move(pair->right.image);
      s.sequence = sequence_++;
      ++stats_.delivered;
      stats_.paired = pairer_.stats().paired;
      stats_.unpaired_left = pairer_.stats().dropped_left;
      stats_.unpaired_right = pairer_.stats().dropped_right;
      return s;
    }
    pollfd fds[2] = {{left_->fd(), POLLIN, 0}, {right_ ? right_->fd() : -1, POLLIN, 0}};
    const int n = ::poll(fds, right_ ? 2 : 1, options_.timeout_ms);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const InputError e(options_.left_device + (right_ ? "," + options_.right_device : ""), "frame",
                         n == 0 ? "no frame within " + std::to_string(options_.timeout_ms) + " ms"
                                : "poll failed: " + errno_text());
      if (!fail(e) || ++consecutive_timeouts_ >= options_.max_timeouts) {
        if (!error_) error_ = e;
        return std::nullopt;
      }
      continue;
    }
    consecutive_timeouts_ = 0;
    try {
      TimedFrame frame;
      if ((fds[0].revents & POLLIN) && left_->dequeue(&frame)) {
        ++stats_.left_rows;
        if (options_.side_by_side) {
          auto [l, r] = split_side_by_side(frame.image);
          ++stats_.right_rows;
          TimedFrame right{frame.t_ns, r.clone(), frame.sequence};
          frame.image = l.clone();
          pairer_.push_left(std::move(frame));
          pairer_.push_right(std::move(right));
        } else {
          pairer_.push_left(std::move(frame));
        }
      }
      if (right_ && (fds[1].revents & POLLIN) && right_->dequeue(&frame)) {
        ++stats_.right_rows;
        pairer_.push_right(std::move(frame));
      }
      if ((fds[0].revents | fds[1].revents) & (POLLERR | POLLHUP | POLLNVAL))
        throw InputError(options_.left_device, "device", "device error or disconnected");
    } catch (const InputError& e) {
      if (!fail(e)) return std::nullopt;
    }
  }
  return std::nullopt;
}

}  // namespace kestrel::stereo_camera
