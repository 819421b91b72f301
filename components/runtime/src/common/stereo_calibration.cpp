#include "kestrel/common/stereo_calibration.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "kestrel/common/error.h"
#include "kestrel/common/parameters.h"

namespace kestrel {
namespace {

template <size_t N>
void read_array(const Parameters& p, const std::string& key, std::array<double, N>* out, bool required) {
  if (!p.has(key)) {
    p.get_doubles(key, {});  // mark as read
    if (required) p.fail(key, "missing");
    return;
  }
  const auto v = p.get_doubles(key, {}, N);
  for (size_t i = 0; i < N; ++i) (*out)[i] = v[i];
}

CameraModel read_camera(const Parameters& p) {
  CameraModel c;
  read_array(p, "K", &c.K, true);
  c.D = p.get_doubles("D", {});
  if (!c.D.empty() && c.D.size() != 4 && c.D.size() != 5 && c.D.size() != 8)
    p.fail("D", "expected 4, 5 or 8 distortion coefficients, got " + std::to_string(c.D.size()));
  c.distortion_model = p.get_choice("distortion_model", "plumb_bob", {"plumb_bob", "radtan", "rational_polynomial"});
  if (c.distortion_model == "radtan") c.distortion_model = "plumb_bob";
  read_array(p, "R", &c.R, false);
  read_array(p, "P", &c.P, false);
  if (c.K[0] <= 0 || c.K[4] <= 0) p.fail("K", "focal lengths must be positive");
  p.reject_unknown();
  return c;
}

void emit_array(YAML::Emitter& e, const char* key, const double* v, size_t n) {
  e << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (size_t i = 0; i < n; ++i) e << v[i];
  e << YAML::EndSeq;
}

void emit_camera(YAML::Emitter& e, const char* key, const CameraModel& c) {
  e << YAML::Key << key << YAML::Value << YAML::BeginMap;
  emit_array(e, "K", c.K.data(), 9);
  emit_array(e, "D", c.D.data(), c.D.size());
  e << YAML::Key << "distortion_model" << YAML::Value << c.distortion_model;
  emit_array(e, "R", c.R.data(), 9);
  emit_array(e, "P", c.P.data(), 12);
  e << YAML::EndMap;
}

}  // namespace

void StereoCalibration::fill_rectified_projections() {
  left.P = {fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0};
  right.P = {fx, 0, cx, -fx * baseline_m, 0, fy, cy, 0, 0, 0, 1, 0};
}

StereoCalibration StereoCalibration::parse(const std::string& yaml_text, const std::string& source) {
  const Parameters p = Parameters::from_string(yaml_text, source);
  StereoCalibration c;
  for (const char* key : {"width", "height", "fx", "fy", "cx", "cy", "baseline"})
    if (!p.has(key)) p.fail(key, "missing (required field of a stereo calibration)");
  c.width = static_cast<int>(p.get_int("width", 0, 1, 100000));
  c.height = static_cast<int>(p.get_int("height", 0, 1, 100000));
  c.fx = p.get_double("fx", 0, 1e-6);
  c.fy = p.get_double("fy", 0, 1e-6);
  c.cx = p.get_double("cx", 0);
  c.cy = p.get_double("cy", 0);
  c.baseline_m = p.get_double("baseline", 0, 1e-6, 100.0);
  c.rectified = p.get_bool("rectified", true);
  c.has_raw = p.has("left") && p.has("right");
  if (c.has_raw) {
    c.left = read_camera(p.child("left"));
    c.right = read_camera(p.child("right"));
    read_array(p, "R_left_to_right", &c.R_left_to_right, !c.rectified);
    read_array(p, "T_left_to_right", &c.T_left_to_right, !c.rectified);
  } else {
    p.child("left");
    p.child("right");
    p.get_doubles("R_left_to_right", {});
    p.get_doubles("T_left_to_right", {});
    if (!c.rectified) p.fail("rectified", "false requires left/right camera models (K, D)");
    c.fill_rectified_projections();
  }
  p.reject_unknown();
  return c;
}

StereoCalibration StereoCalibration::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open calibration file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), path);
}

std::string StereoCalibration::to_yaml() const {
  YAML::Emitter e;
  e.SetDoublePrecision(12);
  e << YAML::BeginMap;
  e << YAML::Key << "width" << YAML::Value << width;
  e << YAML::Key << "height" << YAML::Value << height;
  e << YAML::Key << "fx" << YAML::Value << fx;
  e << YAML::Key << "fy" << YAML::Value << fy;
  e << YAML::Key << "cx" << YAML::Value << cx;
  e << YAML::Key << "cy" << YAML::Value << cy;
  e << YAML::Key << "baseline" << YAML::Value << baseline_m;
  e << YAML::Key << "rectified" << YAML::Value << rectified;
  if (has_raw) {
    emit_camera(e, "left", left);
    emit_camera(e, "right", right);
    emit_array(e, "R_left_to_right", R_left_to_right.data(), 9);
    emit_array(e, "T_left_to_right", T_left_to_right.data(), 3);
  }
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

void StereoCalibration::save(const std::string& path) const {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) throw InputError(path, "", "cannot write calibration file");
    out << to_yaml();
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw InputError(path, "", "cannot rename temp file");
}

}  // namespace kestrel
