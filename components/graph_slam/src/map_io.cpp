// Binary map persistence: "KSLAMMAP" | u32 version | u64 payload bytes | payload | u64 FNV-1a(payload).
#include <cstring>
#include <fstream>
#include <iterator>

#include "graph_slam_impl.h"
#include "kestrel/common/error.h"

namespace kestrel::graph_slam {
namespace {

constexpr char kMagic[8] = {'K', 'S', 'L', 'A', 'M', 'M', 'A', 'P'};
constexpr uint32_t kVersion = 1;

uint64_t fnv1a(const std::string& bytes) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

class Writer {
 public:
  template <typename T>
  void pod(const T& v) {
    buf_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void bytes(const void* p, size_t n) { buf_.append(static_cast<const char*>(p), n); }
  void iso(const Eigen::Isometry3d& T) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) pod(T.matrix()(r, c));
  }
  template <typename T>
  void vec(const std::vector<T>& v) {
    pod<uint64_t>(v.size());
    if (!v.empty()) bytes(v.data(), v.size() * sizeof(T));
  }
  const std::string& str() const { return buf_; }

 private:
  std::string buf_;
};

class Reader {
 public:
  Reader(const std::string& buf, std::string path) : buf_(buf), path_(std::move(path)) {}
  template <typename T>
  T pod(const char* field) {
    need(sizeof(T), field);
    T v;
    std::memcpy(&v, buf_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  void bytes(void* p, size_t n, const char* field) {
    need(n, field);
    std::memcpy(p, buf_.data() + pos_, n);
    pos_ += n;
  }
  Eigen::Isometry3d iso(const char* field) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) T.matrix()(r, c) = pod<double>(field);
    if (!T.matrix().allFinite()) throw InputError(path_, field, "non-finite pose");
    return T;
  }
  template <typename T>
  std::vector<T> vec(const char* field) {
    const uint64_t n = pod<uint64_t>(field);
    if (n > (buf_.size() - pos_) / sizeof(T)) throw InputError(path_, field, "length exceeds file size");
    std::vector<T> v(n);
    if (n) bytes(v.data(), n * sizeof(T), field);
    return v;
  }
  bool done() const { return pos_ == buf_.size(); }

 private:
  void need(size_t n, const char* field) {
    if (pos_ + n > buf_.size()) throw InputError(path_, field, "file is truncated");
  }
  const std::string& buf_;
  std::string path_;
  size_t pos_ = 0;
};

}  // namespace

void GraphSlam::save(const std::string& path) const {
  const auto& s = *impl_;
  Writer w;
  const cv::Mat words = s.vocabulary.words();
  w.pod<int32_t>(words.empty() ? -1 : words.type());
  w.pod<int32_t>(words.cols);
  w.pod<int32_t>(words.rows);
  if (!words.empty()) w.bytes(words.data, words.total() * words.elemSize());
  w.pod<uint64_t>(s.nodes.size());
  for (const auto& n : s.nodes) {
    w.pod<int64_t>(n.frame_id);
    w.pod<double>(n.stamp);
    w.pod<int32_t>(n.session);
    w.pod<int32_t>(n.signature);
    w.iso(n.T_odom_base);
    w.vec(n.word_ids);
    w.vec(n.keypoints);
    w.vec(n.points_camera);
  }
  w.pod<uint64_t>(s.graph.num_nodes());
  for (size_t i = 0; i < s.graph.num_nodes(); ++i) {
    w.iso(s.graph.pose(static_cast<int>(i)));
    w.pod<uint8_t>(s.graph.is_fixed(static_cast<int>(i)) ? 1 : 0);
  }
  w.pod<uint64_t>(s.graph.num_edges());
  for (const auto& e : s.graph.edges()) {
    w.pod<int32_t>(e.from);
    w.pod<int32_t>(e.to);
    w.iso(e.T_from_to);
    for (int k = 0; k < 36; ++k) w.pod<double>(e.information.data()[k]);
    w.pod<uint8_t>(static_cast<uint8_t>(e.type));
    w.pod<uint8_t>(e.active ? 1 : 0);
  }
  w.iso(s.T_map_odom);
  w.pod<int32_t>(s.session);

  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw InputError(path, "", "cannot write map file");
    out.write(kMagic, sizeof kMagic);
    const uint32_t version = kVersion;
    const uint64_t size = w.str().size(), sum = fnv1a(w.str());
    out.write(reinterpret_cast<const char*>(&version), sizeof version);
    out.write(reinterpret_cast<const char*>(&size), sizeof size);
    out.write(w.str().data(), static_cast<std::streamsize>(w.str().size()));
    out.write(reinterpret_cast<const char*>(&sum), sizeof sum);
    if (!out) throw InputError(path, "", "write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw InputError(path, "", "cannot rename temporary map file");
}

GraphSlam GraphSlam::load(const std::string& path, GraphSlamOptions options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot open map file");
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t header = sizeof kMagic + sizeof(uint32_t) + sizeof(uint64_t);
  if (file.size() < header + sizeof(uint64_t)) throw InputError(path, "header", "file is truncated");
  if (std::memcmp(file.data(), kMagic, sizeof kMagic) != 0) throw InputError(path, "magic", "not a Kestrel SLAM map");
  uint32_t version;
  uint64_t size, sum;
  std::memcpy(&version, file.data() + 8, 4);
  std::memcpy(&size, file.data() + 12, 8);
  if (version != kVersion)
    throw InputError(path, "version", "unsupported map version " + std::to_string(version) + " (expected " +
                                          std::to_string(kVersion) + ")");
  if (file.size() != header + size + sizeof(uint64_t)) throw InputError(path, "payload", "file is truncated");
  const std::string payload = file.substr(header, size);
  std::memcpy(&sum, file.data() + header + size, 8);
  if (sum != fnv1a(payload)) throw InputError(path, "checksum", "checksum mismatch (corrupted map)");

  GraphSlam slam(std::move(options));
  auto& s = *slam.impl_;
  Reader r(payload, path);
  const int type = r.pod<int32_t>("vocabulary"), cols = r.pod<int32_t>("vocabulary"),
            rows = r.pod<int32_t>("vocabulary");
  if (rows > 0) {
    if ((type != CV_32F && type != CV_8U) || cols <= 0 || cols > 4096)
      throw InputError(path, "vocabulary", "bad descriptor layout");
    cv::Mat words(rows, cols, type);
    r.bytes(words.data, words.total() * words.elemSize(), "vocabulary");
    s.vocabulary.set_words(words);
  }
  const uint64_t n_nodes = r.pod<uint64_t>("nodes");
  for (uint64_t i = 0; i < n_nodes; ++i) {
    Node n;
    n.frame_id = r.pod<int64_t>("node");
    n.stamp = r.pod<double>("node");
    n.session = r.pod<int32_t>("node");
    n.signature = r.pod<int32_t>("node");
    n.T_odom_base = r.iso("node.T_odom_base");
    n.word_ids = r.vec<int>("node.word_ids");
    n.keypoints = r.vec<cv::Point2f>("node.keypoints");
    n.points_camera = r.vec<cv::Point3f>("node.points_camera");
    for (int wid : n.word_ids)
      if (wid >= rows) throw InputError(path, "node.word_ids", "word id outside the vocabulary");
    if (n.signature >= 0) {
      if (n.signature != static_cast<int>(s.signature_node.size()))
        throw InputError(path, "node.signature", "signatures out of order");
      s.index.add(n.signature, make_term_vector(n.word_ids));
      s.signature_node.push_back(static_cast<int>(i));
    }
    s.nodes.push_back(std::move(n));
  }
  const uint64_t n_poses = r.pod<uint64_t>("graph");
  if (n_poses != n_nodes) throw InputError(path, "graph", "pose count differs from node count");
  for (uint64_t i = 0; i < n_poses; ++i) {
    const int k = s.graph.add_node(r.iso("graph.pose"));
    s.graph.set_fixed(k, r.pod<uint8_t>("graph.fixed") != 0);
  }
  const uint64_t n_edges = r.pod<uint64_t>("edges");
  for (uint64_t i = 0; i < n_edges; ++i) {
    PoseGraphEdge e;
    e.from = r.pod<int32_t>("edge");
    e.to = r.pod<int32_t>("edge");
    e.T_from_to = r.iso("edge.T");
    for (int k = 0; k < 36; ++k) e.information.data()[k] = r.pod<double>("edge.information");
    const uint8_t type_byte = r.pod<uint8_t>("edge.type");
    if (type_byte > 1) throw InputError(path, "edge.type", "unknown edge type");
    e.type = static_cast<EdgeType>(type_byte);
    e.active = r.pod<uint8_t>("edge.active") != 0;
    try {
      s.graph.add_edge(e);
    } catch (const std::invalid_argument& err) {
      throw InputError(path, "edge", err.what());
    }
  }
  s.T_map_odom = r.iso("T_map_odom");
  const int last_session = r.pod<int32_t>("session");
  if (!r.done()) throw InputError(path, "payload", "trailing bytes after the map");
  // A new session begins: its odom frame is unknown until a loop closure relocalises it.
  s.session = last_session + 1;
  s.localized = false;
  s.locked_signatures = s.signature_node.size();
  s.last_node_in_session = -1;
  s.T_map_odom = Eigen::Isometry3d::Identity();
  return slam;
}

}  // namespace kestrel::graph_slam
