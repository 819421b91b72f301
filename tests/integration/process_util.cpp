#include "process_util.h"

#include <gtest/gtest.h>

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace kestrel::test {

std::string kestrel_bin() {
  const char* p = std::getenv("KESTREL_BIN");
  if (!p) throw std::runtime_error("KESTREL_BIN not set (run through ctest)");
  return p;
}

std::string bin_dir() {
  const std::string b = kestrel_bin();
  return b.substr(0, b.rfind('/'));
}

Child spawn(const std::vector<std::string>& argv, const std::string& log_path) {
  Child c;
  c.log_path = log_path;
  c.pid = fork();
  if (c.pid < 0) throw std::runtime_error("fork failed");
  if (c.pid == 0) {
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    setpgid(0, 0);  // its own process group: signals in the test reach only what we aim at
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  return c;
}

KillAtExit::~KillAtExit() {
  if (child.pid <= 0) return;
  kill(child.pid, SIGKILL);
  wait_exit(child, 5);
}

int wait_exit(Child& child, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    int status = 0;
    const pid_t r = waitpid(child.pid, &status, WNOHANG);
    if (r == child.pid) {
      child.pid = -1;
      if (WIFEXITED(status)) return WEXITSTATUS(status);
      if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
      return -2;
    }
    if (std::chrono::steady_clock::now() > end) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

int run(const std::vector<std::string>& argv, std::string* output, double timeout_s) {
  char tmpl[] = "/tmp/kestrel-run-XXXXXX";
  const int fd = mkstemp(tmpl);
  close(fd);
  Child c = spawn(argv, tmpl);
  int code = wait_exit(c, timeout_s);
  if (code == -1) {
    kill(-c.pid, SIGKILL);  // the whole process group: launcher and its children
    wait_exit(c, 5);
  }
  if (output) *output = read_file(tmpl);
  unlink(tmpl);
  return code;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_file(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

bool eventually(const std::function<bool()>& pred, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!pred()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return true;
}

std::vector<pid_t> find_processes(const std::vector<std::string>& needles) {
  std::vector<pid_t> out;
  DIR* d = opendir("/proc");
  if (!d) return out;
  while (dirent* e = readdir(d)) {
    const pid_t pid = static_cast<pid_t>(std::atoi(e->d_name));
    if (pid <= 0) continue;
    std::string cmd = read_file("/proc/" + std::string(e->d_name) + "/cmdline");
    for (char& ch : cmd)
      if (ch == '\0') ch = ' ';
    bool all = true;
    for (const auto& n : needles) all = all && cmd.find(n) != std::string::npos;
    if (all) out.push_back(pid);
  }
  closedir(d);
  return out;
}

std::string test_dir(const std::string& tag) {
  const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string dir = ::testing::TempDir() + "/kestrel-" + tag + "-" + std::to_string(getpid()) +
                          (test ? std::string("-") + test->name() : std::string());
  std::filesystem::remove_all(dir);  // a pid reused from an earlier run must not see its files
  std::filesystem::create_directories(dir);
  return dir;
}

std::string cyclone_config_without_sample_limit() {
  const char* src = std::getenv("KESTREL_SOURCE_DIR");
  if (!src) throw std::runtime_error("KESTREL_SOURCE_DIR not set (run through ctest)");
  std::string xml = read_file(std::string(src) + "/config/cyclonedds/loopback.xml");
  const size_t begin = xml.find("<MaxSampleSize>");
  const size_t end = xml.find("</MaxSampleSize>");
  if (begin == std::string::npos || end == std::string::npos || end < begin)
    throw std::runtime_error("config/cyclonedds/loopback.xml has no <MaxSampleSize> element");
  xml.erase(begin, end + std::string("</MaxSampleSize>").size() - begin);
  return xml;
}

double peak_rss_mib(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::strtod(line.c_str() + 6, nullptr) / 1024.0;  // kB
  return -1;
}

}  // namespace kestrel::test
