#include "kestrel/octomap_mapper/map_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "kestrel/common/error.h"
#include "kestrel/octomap_mapper/octree_delta.h"

namespace kestrel::octomap_mapper {
namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "file", "cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Parses OctoMap's ASCII header ("# ...", "id X", "size N", "res R", "data") and returns the
/// offset of the body. Validates instead of letting OctoMap guess on malformed input.
size_t parse_header(const std::string& bytes, const std::string& path, const std::string& expected_first,
                    std::string* id, size_t* size, double* res) {
  size_t pos = 0;
  int line_no = 0;
  bool seen_first = false, have_res = false, have_data = false;
  *size = 0;
  while (pos < bytes.size()) {
    const size_t nl = bytes.find('\n', pos);
    if (nl == std::string::npos) break;
    std::string line = bytes.substr(pos, nl - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = nl + 1;
    ++line_no;
    if (line_no == 1) {
      if (line.compare(0, expected_first.size(), expected_first) != 0)
        throw InputError(path, "header", "expected '" + expected_first + "'", 1);
      seen_first = true;
      continue;
    }
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string token;
    ls >> token;
    if (token == "id") {
      ls >> *id;
    } else if (token == "size") {
      if (!(ls >> *size)) throw InputError(path, "size", "not a number", line_no);
    } else if (token == "res") {
      if (!(ls >> *res) || !(*res > 0.0) || !std::isfinite(*res))
        throw InputError(path, "res", "not a positive number", line_no);
      have_res = true;
    } else if (token == "data") {
      have_data = true;
      break;
    } else {
      throw InputError(path, "header", "unknown header line '" + line + "'", line_no);
    }
  }
  if (!seen_first) throw InputError(path, "header", "empty or not an OctoMap file");
  if (!have_res) throw InputError(path, "res", "missing in header");
  if (!have_data) throw InputError(path, "data", "header has no 'data' line (truncated?)");
  return pos;
}

}  // namespace

MapFormat map_format_from_path(const std::string& path) {
  if (ends_with(path, ".bt")) return MapFormat::kBinary;
  if (ends_with(path, ".ot")) return MapFormat::kFull;
  throw InputError(path, "extension", "expected .bt (binary) or .ot (full)");
}

std::unique_ptr<octomap::OcTree> load_map(const std::string& path) {
  const MapFormat format = map_format_from_path(path);
  const std::string bytes = read_all(path);
  std::string id = "OcTree";
  size_t size = 0;
  double res = 0.0;
  const size_t body = parse_header(
      bytes, path, format == MapFormat::kBinary ? "# Octomap OcTree binary file" : "# Octomap OcTree file", &id,
      &size, &res);
  if (id != "OcTree") throw InputError(path, "id", "unsupported tree type '" + id + "' (need OcTree)");
  auto tree = std::make_unique<octomap::OcTree>(res);
  if (size == 0) return tree;
  if (!valid_octomap_stream(bytes, body, format == MapFormat::kBinary))
    throw InputError(path, "data",
                     "malformed OctoMap node data (bad child bits, depth > 16, non-finite log-odds, truncated "
                     "or trailing bytes)");
  std::istringstream in(bytes.substr(body), std::ios::binary);
  if (format == MapFormat::kBinary)
    tree->readBinaryData(in);
  else
    tree->readData(in);
  if (!in) throw InputError(path, "data", "truncated or corrupt OctoMap data");
  if (tree->size() != size)
    throw InputError(path, "size", "header says " + std::to_string(size) + " nodes, data holds " +
                                       std::to_string(tree->size()));
  const std::streamoff consumed = in.tellg();
  if (consumed < 0 || static_cast<size_t>(consumed) != bytes.size() - body)
    throw InputError(path, "data", "trailing bytes after the tree data");
  return tree;
}

std::string serialize_map(const octomap::OcTree& tree, MapFormat format) {
  std::ostringstream out(std::ios::binary);
  if (format == MapFormat::kBinary) {
    if (!tree.writeBinaryConst(out)) throw std::runtime_error("OctoMap writeBinaryConst failed");
  } else {
    if (!tree.write(out)) throw std::runtime_error("OctoMap write failed");
  }
  return out.str();
}

void write_file_atomically(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot create " + tmp + ": " + std::strerror(errno));
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string err = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      throw std::runtime_error("cannot write " + tmp + ": " + err);
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
    throw std::runtime_error("cannot flush " + tmp + ": " + std::strerror(errno));
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string err = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw std::runtime_error("cannot rename " + tmp + " to " + path + ": " + err);
  }
  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void save_map(const octomap::OcTree& tree, const std::string& path) {
  write_file_atomically(path, serialize_map(tree, map_format_from_path(path)));
}

nlohmann::json map_info(const octomap::OcTree& tree) {
  nlohmann::json j;
  j["resolution_m"] = tree.getResolution();
  j["nodes"] = tree.size();
  size_t leaves = 0, occupied = 0, free_leaves = 0;
  double occ_volume = 0.0, free_volume = 0.0;
  double lo[3] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                  std::numeric_limits<double>::infinity()};
  double hi[3] = {-lo[0], -lo[1], -lo[2]};
  std::vector<size_t> depth_hist(17, 0);
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    ++leaves;
    const double size = it.getSize();
    const double volume = size * size * size;
    if (tree.isNodeOccupied(*it)) {
      ++occupied;
      occ_volume += volume;
    } else {
      ++free_leaves;
      free_volume += volume;
    }
    ++depth_hist[it.getDepth()];
    const octomap::point3d c = it.getCoordinate();
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::min(lo[i], c(i) - size / 2);
      hi[i] = std::max(hi[i], c(i) + size / 2);
    }
  }
  j["leaves"] = leaves;
  j["occupied_leaves"] = occupied;
  j["free_leaves"] = free_leaves;
  j["occupied_volume_m3"] = occ_volume;
  j["free_volume_m3"] = free_volume;
  if (leaves > 0) {
    j["bounds_min"] = {lo[0], lo[1], lo[2]};
    j["bounds_max"] = {hi[0], hi[1], hi[2]};
  } else {
    j["bounds_min"] = nullptr;
    j["bounds_max"] = nullptr;
  }
  j["memory_bytes"] = tree.memoryUsage();
  nlohmann::json hist = nlohmann::json::object();
  for (size_t d = 0; d < depth_hist.size(); ++d)
    if (depth_hist[d]) hist[std::to_string(d)] = depth_hist[d];
  j["leaves_per_depth"] = hist;
  return j;
}

}  // namespace kestrel::octomap_mapper
