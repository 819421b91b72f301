// Replay main(): runs LLVMFuzzerTestOneInput on every file named on the command line (directories
// are expanded, non-recursive). Used by the g++ CTest replay of the seed corpus and regressions.
//   --expect-failure FILE...  runs each input in a child process and succeeds only if every
//                             child crashed or failed (open bugs, regressions/open_bugs.txt).
#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  bool expect_failure = false;
  int first = 1;
  if (argc > 1 && std::string(argv[1]) == "--expect-failure") {
    expect_failure = true;
    first = 2;
  }
  for (int i = first; i < argc; ++i) {
    fs::path p(argv[i]);
    if (fs::is_directory(p)) {
      for (const auto& e : fs::directory_iterator(p))
        if (e.is_regular_file() && e.path().filename().string()[0] != '.') files.push_back(e.path());
    } else if (fs::exists(p)) {
      files.push_back(p);
    }
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::printf("replay %s (%zu bytes)\n", f.string().c_str(), bytes.size());
    std::fflush(stdout);
    if (expect_failure) {
      const pid_t child = fork();
      if (child == 0) {
        LLVMFuzzerTestOneInput(bytes.data(), bytes.size());
        _exit(0);
      }
      int status = 0;
      waitpid(child, &status, 0);
      if (WIFEXITED(status) && WEXITSTATUS(status) == 0) {
        std::printf("%s no longer fails: the bug is fixed, remove it from open_bugs.txt\n",
                    f.string().c_str());
        return 1;
      }
      std::printf("still fails as expected (open bug)\n");
      continue;
    }
    LLVMFuzzerTestOneInput(bytes.data(), bytes.size());
  }
  std::printf("replayed %zu inputs\n", files.size());
  return files.empty() ? 1 : 0;
}
