// Paths to the shared real data (tests run from the repository root).
#pragma once

#include <filesystem>
#include <string>

namespace kestrel::features::test {
inline const std::string kData = "../shared/data/";
inline bool have(const std::string& rel) { return std::filesystem::exists(kData + rel); }
}  // namespace kestrel::features::test
