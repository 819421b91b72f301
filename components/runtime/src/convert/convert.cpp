#include "kestrel/rt/convert.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "kestrel/common/error.h"
#include "kestrel/rt/clock.h"
#include "kestrel/rt/message.h"

namespace kestrel::rt {

cv::Mat image_view(const sensor_msgs_msg_dds__Image_& image, const std::string& source) {
  const std::string enc = get_string(image.encoding);
  int type;
  size_t bpp;
  if (enc == "mono8" || enc == "8UC1") {
    type = CV_8UC1;
    bpp = 1;
  } else if (enc == "rgb8" || enc == "bgr8" || enc == "8UC3") {
    type = CV_8UC3;
    bpp = 3;
  } else if (enc == "32FC1") {
    type = CV_32FC1;
    bpp = 4;
  } else {
    throw InputError(source, "encoding", "unsupported image encoding '" + enc + "' (mono8, rgb8, bgr8, 32FC1)");
  }
  if (image.width == 0 || image.height == 0 || image.width > 16384 || image.height > 16384)
    throw InputError(source, "width/height",
                     "implausible image size " + std::to_string(image.width) + "x" + std::to_string(image.height));
  if (image.step < image.width * bpp)
    throw InputError(source, "step", "row step " + std::to_string(image.step) + " smaller than width * pixel size");
  if (static_cast<uint64_t>(image.step) * image.height > image.data._length)
    throw InputError(source, "data",
                     "holds " + std::to_string(image.data._length) + " bytes, " +
                         std::to_string(static_cast<uint64_t>(image.step) * image.height) + " needed");
  if (image.is_bigendian && bpp > 1) throw InputError(source, "is_bigendian", "big-endian pixels are not supported");
  return cv::Mat(static_cast<int>(image.height), static_cast<int>(image.width), type, image.data._buffer, image.step);
}

void fill_image(sensor_msgs_msg_dds__Image_& image, const cv::Mat& mat, int64_t stamp_ns, const std::string& frame_id,
                const std::string& color_encoding) {
  fill_header(image.header, stamp_ns, frame_id);
  std::string enc;
  if (mat.type() == CV_8UC1) enc = "mono8";
  else if (mat.type() == CV_8UC3) enc = color_encoding;
  else if (mat.type() == CV_32FC1) enc = "32FC1";
  else throw std::invalid_argument("fill_image: unsupported cv::Mat type");
  set_string(image.encoding, enc);
  image.height = static_cast<uint32_t>(mat.rows);
  image.width = static_cast<uint32_t>(mat.cols);
  image.is_bigendian = 0;
  image.step = static_cast<uint32_t>(mat.cols * mat.elemSize());
  resize_sequence(image.data, static_cast<size_t>(image.step) * image.height);
  for (int r = 0; r < mat.rows; ++r) std::memcpy(image.data._buffer + r * image.step, mat.ptr(r), image.step);
}

namespace {
void fill_info(sensor_msgs_msg_dds__CameraInfo_& info, const StereoCalibration& c, const CameraModel& m,
               int64_t stamp_ns, const std::string& frame_id) {
  fill_header(info.header, stamp_ns, frame_id);
  info.width = static_cast<uint32_t>(c.width);
  info.height = static_cast<uint32_t>(c.height);
  set_string(info.distortion_model, m.distortion_model);
  assign_sequence(info.d, m.D.data(), m.D.size());
  std::memcpy(info.k, m.K.data(), sizeof(info.k));
  std::memcpy(info.r, m.R.data(), sizeof(info.r));
  std::memcpy(info.p, m.P.data(), sizeof(info.p));
}

void check_finite(const double* v, size_t n, const std::string& source, const std::string& field) {
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) throw InputError(source, field, "contains NaN/inf");
}
}  // namespace

void fill_camera_infos(sensor_msgs_msg_dds__CameraInfo_& left, sensor_msgs_msg_dds__CameraInfo_& right,
                       const StereoCalibration& calibration, int64_t stamp_ns, const std::string& frame_id) {
  StereoCalibration c = calibration;
  if (!c.has_raw) {
    c.left.K = {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
    c.right.K = c.left.K;
  }
  if (c.left.P[0] == 0) {
    const auto K_left = c.left.K, K_right = c.right.K;
    c.fill_rectified_projections();
    c.left.K = K_left;
    c.right.K = K_right;
  }
  fill_info(left, c, c.left, stamp_ns, frame_id);
  fill_info(right, c, c.right, stamp_ns, frame_id);
}

void fill_stereo_frame(kestrel_msg_dds__StereoFrame_& frame, const cv::Mat& left, const cv::Mat& right,
                       const StereoCalibration& calibration, int64_t stamp_ns, uint64_t sequence,
                       const std::string& frame_id) {
  fill_header(frame.header, stamp_ns, frame_id);
  frame.sequence_number = sequence;
  frame.rectified = calibration.rectified;
  frame.baseline = calibration.baseline_m;
  fill_image(frame.left, left, stamp_ns, frame_id);
  fill_image(frame.right, right, stamp_ns, frame_id);
  fill_camera_infos(frame.left_info, frame.right_info, calibration, stamp_ns, frame_id);
}

StereoCalibration calibration_from_frame(const kestrel_msg_dds__StereoFrame_& frame, const std::string& source) {
  const auto& l = frame.left_info;
  const auto& r = frame.right_info;
  check_finite(l.p, 12, source, "left_info.p");
  check_finite(r.p, 12, source, "right_info.p");
  check_finite(l.k, 9, source, "left_info.k");
  check_finite(r.k, 9, source, "right_info.k");
  StereoCalibration c;
  c.width = static_cast<int>(l.width);
  c.height = static_cast<int>(l.height);
  c.fx = l.p[0];
  c.fy = l.p[5];
  c.cx = l.p[2];
  c.cy = l.p[6];
  if (!(c.fx > 0) || !(c.fy > 0)) throw InputError(source, "left_info.p", "focal length must be positive");
  c.baseline_m = r.p[3] != 0 ? -r.p[3] / r.p[0] : frame.baseline;
  if (!(c.baseline_m > 0)) throw InputError(source, "right_info.p", "baseline (-Tx/fx) must be positive");
  c.rectified = frame.rectified;
  auto copy_model = [](const sensor_msgs_msg_dds__CameraInfo_& info, CameraModel& m) {
    std::memcpy(m.K.data(), info.k, sizeof(info.k));
    std::memcpy(m.R.data(), info.r, sizeof(info.r));
    std::memcpy(m.P.data(), info.p, sizeof(info.p));
    m.D.assign(info.d._buffer, info.d._buffer + info.d._length);
    m.distortion_model = get_string(info.distortion_model);
  };
  copy_model(l, c.left);
  copy_model(r, c.right);
  c.has_raw = !frame.rectified;
  return c;
}

Eigen::Isometry3d to_isometry(const geometry_msgs_msg_dds__Pose_& pose, const std::string& source) {
  const double v[7] = {pose.position.x,    pose.position.y,    pose.position.z,   pose.orientation.x,
                       pose.orientation.y, pose.orientation.z, pose.orientation.w};
  check_finite(v, 7, source, "pose");
  Eigen::Quaterniond q(pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z);
  if (q.norm() < 1e-6) throw InputError(source, "pose.orientation", "zero quaternion");
  q.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return T;
}

void fill_pose(geometry_msgs_msg_dds__Pose_& pose, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  pose.position.x = T.translation().x();
  pose.position.y = T.translation().y();
  pose.position.z = T.translation().z();
  pose.orientation.x = q.x();
  pose.orientation.y = q.y();
  pose.orientation.z = q.z();
  pose.orientation.w = q.w();
}

Eigen::Isometry3d to_isometry(const geometry_msgs_msg_dds__Transform_& t, const std::string& source) {
  geometry_msgs_msg_dds__Pose_ p;
  p.position = {t.translation.x, t.translation.y, t.translation.z};
  p.orientation = {t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w};
  return to_isometry(p, source);
}

void fill_transform(geometry_msgs_msg_dds__Transform_& t, const Eigen::Isometry3d& T) {
  geometry_msgs_msg_dds__Pose_ p;
  fill_pose(p, T);
  t.translation = {p.position.x, p.position.y, p.position.z};
  t.rotation = {p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w};
}

void fill_header(std_msgs_msg_dds__Header_& header, int64_t stamp_ns, const std::string& frame_id) {
  header.stamp = to_time(stamp_ns);
  set_string(header.frame_id, frame_id);
}

void fill_cloud_xyz(sensor_msgs_msg_dds__PointCloud2_& cloud, const std::vector<Eigen::Vector3f>& points,
                    int64_t stamp_ns, const std::string& frame_id) {
  fill_header(cloud.header, stamp_ns, frame_id);
  cloud.height = 1;
  cloud.width = static_cast<uint32_t>(points.size());
  resize_sequence(cloud.fields, 3);
  const char* names[3] = {"x", "y", "z"};
  for (uint32_t i = 0; i < 3; ++i) {
    cloud.fields._buffer[i].name = dds_string_dup(names[i]);
    cloud.fields._buffer[i].offset = 4 * i;
    cloud.fields._buffer[i].datatype = 7;  // PointField FLOAT32
    cloud.fields._buffer[i].count = 1;
  }
  cloud.is_bigendian = false;
  cloud.point_step = 12;
  cloud.row_step = 12 * cloud.width;
  resize_sequence(cloud.data, static_cast<size_t>(cloud.row_step));
  for (size_t i = 0; i < points.size(); ++i) std::memcpy(cloud.data._buffer + 12 * i, points[i].data(), 12);
  cloud.is_dense = true;
}

std::vector<Eigen::Vector3f> cloud_xyz(const sensor_msgs_msg_dds__PointCloud2_& cloud, const std::string& source) {
  int offset[3] = {-1, -1, -1};
  for (uint32_t i = 0; i < cloud.fields._length; ++i) {
    const auto& f = cloud.fields._buffer[i];
    const std::string n = get_string(f.name);
    const int axis = n == "x" ? 0 : n == "y" ? 1 : n == "z" ? 2 : -1;
    if (axis < 0) continue;
    if (f.datatype != 7) throw InputError(source, "fields." + n, "only float32 coordinates are supported");
    offset[axis] = static_cast<int>(f.offset);
  }
  for (int a = 0; a < 3; ++a)
    if (offset[a] < 0) throw InputError(source, "fields", "needs float32 x, y and z fields");
  if (cloud.is_bigendian) throw InputError(source, "is_bigendian", "big-endian clouds are not supported");
  const uint64_t n = static_cast<uint64_t>(cloud.width) * cloud.height;
  const int max_offset = std::max({offset[0], offset[1], offset[2]});
  if (cloud.point_step < 12 || static_cast<uint64_t>(max_offset) + 4 > cloud.point_step)
    throw InputError(source, "point_step", "too small for its fields");
  if (n > cloud.data._length / cloud.point_step)  // not n * point_step: that wraps for crafted sizes
    throw InputError(source, "data", "shorter than width * height * point_step");
  std::vector<Eigen::Vector3f> out;
  out.reserve(n);
  for (uint64_t i = 0; i < n; ++i) {
    const uint8_t* p = cloud.data._buffer + i * cloud.point_step;
    Eigen::Vector3f v;
    for (int a = 0; a < 3; ++a) std::memcpy(&v[a], p + offset[a], 4);
    if (v.allFinite()) out.push_back(v);
  }
  return out;
}

void fill_path(nav_msgs_msg_dds__Path_& path, const std::vector<Eigen::Vector3d>& waypoints, int64_t stamp_ns,
               const std::string& frame_id) {
  fill_header(path.header, stamp_ns, frame_id);
  resize_sequence(path.poses, waypoints.size());
  for (size_t i = 0; i < waypoints.size(); ++i) {
    auto& p = path.poses._buffer[i];
    fill_header(p.header, stamp_ns, frame_id);
    p.pose.position = {waypoints[i].x(), waypoints[i].y(), waypoints[i].z()};
    p.pose.orientation.w = 1.0;
  }
}

std::vector<Eigen::Vector3d> path_points(const nav_msgs_msg_dds__Path_& path, const std::string& source) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(path.poses._length);
  for (uint32_t i = 0; i < path.poses._length; ++i) {
    const auto& p = path.poses._buffer[i].pose.position;
    const Eigen::Vector3d v(p.x, p.y, p.z);
    if (!v.allFinite()) throw InputError(source, "poses[" + std::to_string(i) + "]", "non-finite waypoint");
    out.push_back(v);
  }
  return out;
}

cv::Mat camera_image(const sensor_msgs_msg_dds__Image_& image, const std::string& source, const std::string& field) {
  const cv::Mat view = image_view(image, source + "." + field);
  if (view.depth() != CV_8U)
    throw InputError(source, field + ".encoding", "'" + get_string(image.encoding) + "' is not an 8-bit camera image");
  if (view.channels() == 3 && get_string(image.encoding) == "rgb8") {
    cv::Mat bgr;
    cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
    return bgr;
  }
  return view;
}

std::vector<double> camera_signature(const kestrel_msg_dds__StereoFrame_& f) {
  std::vector<double> s = {f.rectified ? 1.0 : 0.0, f.baseline};
  for (const sensor_msgs_msg_dds__CameraInfo_* info : {&f.left_info, &f.right_info}) {
    s.insert(s.end(), {static_cast<double>(info->width), static_cast<double>(info->height)});
    s.insert(s.end(), std::begin(info->k), std::end(info->k));
    s.insert(s.end(), std::begin(info->r), std::end(info->r));
    s.insert(s.end(), std::begin(info->p), std::end(info->p));
    for (uint32_t i = 0; i < info->d._length; ++i) s.push_back(info->d._buffer[i]);
    s.push_back(static_cast<double>(info->d._length));
  }
  return s;
}

}  // namespace kestrel::rt
