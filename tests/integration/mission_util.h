// Shared helpers of the DDS mission tests (mission_*_test.cpp): launch-file variants of the
// shipped config/mission_*.yaml written to a per-test directory, report.json reading, and a
// /sim/vehicle_pose tracker.
#pragma once

#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <vector>

namespace kestrel::test {

/// Fresh directory under the gtest temp dir, named after the running test.
std::string mission_tmpdir(const std::string& tag);

/// Reads config/<shipped>, makes dds_config absolute (or replaces it by `dds_config`), points
/// every `out_dir:` of the file at `out_dir`, applies the literal replacements `edits`
/// (each must match, else the test fails), writes DIR/<name> and returns its path.
std::string mission_launch_file(const std::string& shipped, const std::string& dir, const std::string& name,
                                const std::string& out_dir,
                                const std::vector<std::pair<std::string, std::string>>& edits = {},
                                const std::string& dds_config = "");

/// report.json of a finished run (empty object + test failure when missing or unparsable).
nlohmann::json read_report(const std::string& out_dir);

/// Seconds since the first call in this process (a common wall clock for measured intervals).
double wall_s();

/// Waits until `text` appears in the file (polling every 10 ms); returns wall_s() of the first
/// sighting or -1 on timeout.
double wait_for_log(const std::string& path, const std::string& text, double timeout_s, size_t from_offset = 0);

}  // namespace kestrel::test
