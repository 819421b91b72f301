// Fuzz target: kestrel::read_trajectory on a temp file. The first byte selects the format
// (TUM / KITTI / EuRoC CSV), the rest is the file content.
// Contract: bad input throws kestrel::InputError / std::invalid_argument only.
#include <cstdint>
#include <stdexcept>
#include <string>

#include "fuzz_common.h"
#include "kestrel/common/error.h"
#include "kestrel/common/trajectory_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const kestrel::TrajectoryFormat kFormats[] = {kestrel::TrajectoryFormat::kTum,
                                                       kestrel::TrajectoryFormat::kKitti,
                                                       kestrel::TrajectoryFormat::kEuroc};
  const kestrel::TrajectoryFormat format = kFormats[data[0] % 3];
  const std::string path = kestrel::fuzz::scratch_dir() + "/trajectory.txt";
  kestrel::fuzz::write_file(path, data + 1, size - 1);
  try {
    (void)kestrel::read_trajectory(path, format);
  } catch (const kestrel::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
