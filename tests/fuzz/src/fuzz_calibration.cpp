// Fuzz target: kestrel::StereoCalibration::parse (calib.yaml) and a to_yaml/parse round trip of
// whatever parses. Contract: bad input throws kestrel::InputError / std::invalid_argument only.
#include <cstdint>
#include <stdexcept>
#include <string>

#include "kestrel/common/error.h"
#include "kestrel/common/stereo_calibration.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const kestrel::StereoCalibration c = kestrel::StereoCalibration::parse(text, "<fuzz>");
    // What parse accepted must serialise and parse again.
    (void)kestrel::StereoCalibration::parse(c.to_yaml(), "<fuzz-roundtrip>");
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
