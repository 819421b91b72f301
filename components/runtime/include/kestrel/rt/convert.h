// Conversions between topic messages and the types the algorithm libraries use (cv::Mat,
// Eigen, StereoCalibration). Decoders validate what they read (sizes, encodings, NaN) and
// throw kestrel::InputError naming the topic field, so a bad peer cannot crash a component.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "kestrel/common/stereo_calibration.h"
#include "kestrel/rt/msgs.h"

namespace kestrel::rt {

// --- images -----------------------------------------------------------------------------
/// Wraps the message's pixels without copying (valid while the message lives). Supports
/// mono8, rgb8/bgr8, 32FC1. `source` names the topic for errors.
cv::Mat image_view(const sensor_msgs_msg_dds__Image_& image, const std::string& source);
/// An 8-bit camera image for feature extraction: mono8 as a view, bgr8 as a view, rgb8
/// converted to BGR (OpenCV's order). Throws InputError (source, `field`.encoding) otherwise.
cv::Mat camera_image(const sensor_msgs_msg_dds__Image_& image, const std::string& source, const std::string& field);
/// Copies `mat` (CV_8UC1 -> mono8, CV_8UC3 -> `color_encoding`, CV_32FC1 -> 32FC1) into `image`.
void fill_image(sensor_msgs_msg_dds__Image_& image, const cv::Mat& mat, int64_t stamp_ns, const std::string& frame_id,
                const std::string& color_encoding = "bgr8");

// --- calibration ------------------------------------------------------------------------
void fill_camera_infos(sensor_msgs_msg_dds__CameraInfo_& left, sensor_msgs_msg_dds__CameraInfo_& right,
                       const StereoCalibration& calibration, int64_t stamp_ns, const std::string& frame_id);
/// Fills every field of a stereo pair message: header and both images stamped `stamp_ns` in
/// `frame_id` (the left optical frame), rectified flag, baseline (m) and both camera infos.
void fill_stereo_frame(kestrel_msg_dds__StereoFrame_& frame, const cv::Mat& left, const cv::Mat& right,
                       const StereoCalibration& calibration, int64_t stamp_ns, uint64_t sequence,
                       const std::string& frame_id);
/// Every StereoFrame field a consumer's rectifier / calibration depends on (rectified flag,
/// baseline, both cameras' size, K, R, P, D): compare two signatures to detect a calibration change.
std::vector<double> camera_signature(const kestrel_msg_dds__StereoFrame_& frame);
/// Rectified model from a frame's camera infos (fx, fy, cx, cy from left P; baseline from
/// right P's Tx = -fx * B); raw K/D/R kept when the frame is not rectified.
StereoCalibration calibration_from_frame(const kestrel_msg_dds__StereoFrame_& frame, const std::string& source);

// --- geometry ---------------------------------------------------------------------------
/// Throws InputError on NaN/inf or a zero quaternion.
Eigen::Isometry3d to_isometry(const geometry_msgs_msg_dds__Pose_& pose, const std::string& source);
void fill_pose(geometry_msgs_msg_dds__Pose_& pose, const Eigen::Isometry3d& T);
Eigen::Isometry3d to_isometry(const geometry_msgs_msg_dds__Transform_& t, const std::string& source);
void fill_transform(geometry_msgs_msg_dds__Transform_& t, const Eigen::Isometry3d& T);
void fill_header(std_msgs_msg_dds__Header_& header, int64_t stamp_ns, const std::string& frame_id);

// --- point clouds (x, y, z float32, point_step 12, height 1) ------------------------------
void fill_cloud_xyz(sensor_msgs_msg_dds__PointCloud2_& cloud, const std::vector<Eigen::Vector3f>& points,
                    int64_t stamp_ns, const std::string& frame_id);
/// Accepts any PointCloud2 with float32 x, y, z fields; skips non-finite points.
std::vector<Eigen::Vector3f> cloud_xyz(const sensor_msgs_msg_dds__PointCloud2_& cloud, const std::string& source);

// --- paths ------------------------------------------------------------------------------
void fill_path(nav_msgs_msg_dds__Path_& path, const std::vector<Eigen::Vector3d>& waypoints, int64_t stamp_ns,
               const std::string& frame_id = "map");
std::vector<Eigen::Vector3d> path_points(const nav_msgs_msg_dds__Path_& path, const std::string& source);

}  // namespace kestrel::rt
