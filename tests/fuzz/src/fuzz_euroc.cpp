// Fuzz target: EuRoC dataset reader (components/datasets).
// The first byte selects what the rest of the input is:
//   0: a cam sensor.yaml              -> load_euroc_camera, euroc_stereo_calibration
//   1: mav0/cam0/data.csv (cam1 gets a fixed valid data.csv) -> EurocSource + next()
//   2: mav0/state_groundtruth_estimate0/data.csv (valid cams) -> EurocSource ground truth
//   3: top-level calib.yaml (valid cams)                       -> EurocSource calibration
// Images are never present, so next() exercises the missing-file paths.
// Contract: bad input throws kestrel::InputError / std::invalid_argument only.
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "fuzz_common.h"
#include "kestrel/common/error.h"
#include "kestrel/datasets/euroc.h"

namespace {

// A valid EuRoC cam sensor.yaml (values of V1_01 cam0 / cam1).
std::string sensor_yaml(const std::string& t_bs, const std::string& intrinsics, const std::string& distortion) {
  return "%YAML:1.0\nsensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [" + t_bs +
         ", 0.0, 0.0, 0.0, 1.0]\nrate_hz: 20\nresolution: [752, 480]\ncamera_model: pinhole\n"
         "intrinsics: [" + intrinsics + "]\ndistortion_model: radial-tangential\n"
         "distortion_coefficients: [" + distortion + "]\n";
}
const std::string kSensorYaml = sensor_yaml(
    "0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975, 0.999557249008, "
    "0.0149672133247, 0.025715529948, -0.064676986768, -0.0257744366974, 0.00375618835797, "
    "0.999660727178, 0.00981073058949",
    "458.654, 457.296, 367.215, 248.375", "-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05");
const std::string kSensorYaml1 = sensor_yaml(
    "0.0125552670891, -0.999755099723, 0.0182237714554, -0.0198435579556, 0.999598781151, "
    "0.0130119051815, 0.0251588363115, 0.0453689425024, -0.0253898008918, 0.0179005838253, "
    "0.999517347078, 0.00786212447038",
    "457.587, 456.134, 379.999, 255.238", "-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05");
const char* kDataCsv =
    "#timestamp [ns],filename\n"
    "1403715273262142976,1403715273262142976.png\n"
    "1403715273312143104,1403715273312143104.png\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fs = std::filesystem;
  if (size < 1) return 0;
  const int mode = data[0] % 4;
  const uint8_t* body = data + 1;
  const size_t body_size = size - 1;
  const std::string root = kestrel::fuzz::scratch_dir() + "/euroc";
  try {
    if (mode == 0) {
      const std::string path = kestrel::fuzz::scratch_dir() + "/sensor.yaml";
      kestrel::fuzz::write_file(path, body, body_size);
      const kestrel::datasets::EurocCamera cam = kestrel::datasets::load_euroc_camera(path);
      kestrel::fuzz::write_file(path, kSensorYaml1);
      const kestrel::datasets::EurocCamera right = kestrel::datasets::load_euroc_camera(path);
      (void)kestrel::datasets::euroc_stereo_calibration(cam, right);
      return 0;
    }
    fs::remove_all(root);
    fs::create_directories(root + "/mav0/cam0/data");
    fs::create_directories(root + "/mav0/cam1/data");
    kestrel::fuzz::write_file(root + "/mav0/cam0/sensor.yaml", kSensorYaml);
    kestrel::fuzz::write_file(root + "/mav0/cam1/sensor.yaml", kSensorYaml1);
    kestrel::fuzz::write_file(root + "/mav0/cam1/data.csv", kDataCsv);
    if (mode == 1) {
      kestrel::fuzz::write_file(root + "/mav0/cam0/data.csv", body, body_size);
    } else {
      kestrel::fuzz::write_file(root + "/mav0/cam0/data.csv", kDataCsv);
    }
    if (mode == 2) {
      fs::create_directories(root + "/mav0/state_groundtruth_estimate0");
      kestrel::fuzz::write_file(root + "/mav0/state_groundtruth_estimate0/data.csv", body, body_size);
    }
    if (mode == 3) kestrel::fuzz::write_file(root + "/calib.yaml", body, body_size);
    kestrel::datasets::EurocSource source(root);
    (void)source.calibration();
    (void)source.ground_truth();
    (void)source.size_hint();
    for (int i = 0; i < 8; ++i) {
      if (!source.next()) break;
    }
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
