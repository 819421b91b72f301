// `kestrel`: the single entry point. Subcommands are registered by the feature folders
// (KESTREL_REGISTER_COMMAND); this file only dispatches and prints help.
#include <cstdio>
#include <string>
#include <vector>

#include "kestrel/common/cli.h"

namespace {

void print_overview() {
  std::printf("kestrel - stereo-vision navigation for small multirotors on Cyclone DDS\n\n");
  std::printf("usage: kestrel <command> [options]   (kestrel <command> --help for details)\n\ncommands:\n");
  for (const auto* c : kestrel::cli::CommandRegistry::instance().all())
    std::printf("  %-24s %s\n", c->path.c_str(), c->summary.c_str());
  std::printf("\nexit codes: 0 ok, 1 failure, 2 usage, 3 bad input, 4 runtime error, 130 interrupted\n");
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    print_overview();
    return args.empty() ? kestrel::cli::kUsage : kestrel::cli::kOk;
  }
  if (args[0] == "--version") {
    std::printf("kestrel 0.1.0\n");
    return 0;
  }
  size_t consumed = 0;
  const auto* command = kestrel::cli::CommandRegistry::instance().find(args, &consumed);
  if (!command) {
    std::fprintf(stderr, "kestrel: unknown command '%s' (see kestrel --help)\n", args[0].c_str());
    return kestrel::cli::kUsage;
  }
  std::vector<std::string> rest(args.begin() + static_cast<long>(consumed), args.end());
  for (const auto& a : rest) {
    if (a == "--help" || a == "-h") {
      std::printf("kestrel %s - %s\n\n%s\n", command->path.c_str(), command->summary.c_str(),
                  command->usage.c_str());
      return kestrel::cli::kOk;
    }
  }
  return kestrel::cli::run_guarded([&] { return command->run(rest); });
}
