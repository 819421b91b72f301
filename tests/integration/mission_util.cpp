#include "mission_util.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "process_util.h"

namespace kestrel::test {

std::string mission_tmpdir(const std::string& tag) { return test_dir("mission-" + tag); }

std::string mission_launch_file(const std::string& shipped, const std::string& dir, const std::string& name,
                                const std::string& out_dir,
                                const std::vector<std::pair<std::string, std::string>>& edits,
                                const std::string& dds_config) {
  std::string text = read_file("config/" + shipped);
  EXPECT_FALSE(text.empty()) << "config/" << shipped;
  auto replace_all = [&](const std::string& from, const std::string& to) {
    size_t n = 0;
    for (size_t pos = text.find(from); pos != std::string::npos; pos = text.find(from, pos + to.size()), ++n)
      text.replace(pos, from.size(), to);
    return n;
  };
  const std::string cwd = std::filesystem::current_path().string();
  EXPECT_EQ(replace_all("dds_config: cyclonedds/loopback.xml",
                        "dds_config: " + (dds_config.empty() ? cwd + "/config/cyclonedds/loopback.xml" : dds_config)),
            1u);
  // Every `out_dir: X` line -> out_dir.
  for (size_t pos = text.find("out_dir: "); pos != std::string::npos; pos = text.find("out_dir: ", pos + 1)) {
    const size_t end = text.find('\n', pos);
    text.replace(pos, end - pos, "out_dir: " + out_dir);
  }
  for (const auto& [from, to] : edits) EXPECT_GE(replace_all(from, to), 1u) << "edit not applicable: " << from;
  const std::string path = dir + "/" + name;
  write_file(path, text);
  return path;
}

nlohmann::json read_report(const std::string& out_dir) {
  const std::string text = read_file(out_dir + "/report.json");
  if (text.empty()) {
    ADD_FAILURE() << "no " << out_dir << "/report.json";
    return nlohmann::json::object();
  }
  try {
    return nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    ADD_FAILURE() << out_dir << "/report.json: " << e.what();
    return nlohmann::json::object();
  }
}

double wall_s() {
  static const auto t0 = std::chrono::steady_clock::now();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double wait_for_log(const std::string& path, const std::string& text, double timeout_s, size_t from_offset) {
  const double deadline = wall_s() + timeout_s;
  while (wall_s() < deadline) {
    const std::string log = read_file(path);
    if (log.size() > from_offset && log.find(text, from_offset) != std::string::npos) return wall_s();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return -1;
}

}  // namespace kestrel::test
