// GroundServer on websocketpp (header-only, Debian libwebsocketpp-dev) over standalone ASIO.
#ifndef ASIO_STANDALONE
#define ASIO_STANDALONE
#endif
#include "kestrel/ground_station/ground_server.h"

#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <unordered_map>

#include "kestrel/common/error.h"
#include "kestrel/common/log.h"
#include "kestrel/ground_station/voxel_frame.h"

namespace kestrel::ground {

namespace fs = std::filesystem;
using nlohmann::json;
using WsServer = websocketpp::server<websocketpp::config::asio>;
using Hdl = websocketpp::connection_hdl;
using Opcode = websocketpp::frame::opcode::value;

namespace {

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

json points_json(const std::vector<Vec3>& points) {
  json a = json::array();
  for (const auto& p : points) a.push_back({p.x, p.y, p.z});
  return a;
}

bool finite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

const char* content_type(const std::string& ext) {
  static const std::map<std::string, const char*> kTypes = {
      {".html", "text/html; charset=utf-8"}, {".js", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},   {".json", "application/json"},
      {".png", "image/png"},                 {".svg", "image/svg+xml"},
      {".ico", "image/x-icon"},              {".map", "application/json"}};
  auto it = kTypes.find(ext);
  return it == kTypes.end() ? "application/octet-stream" : it->second;
}

struct Outgoing {
  std::string payload;
  Opcode opcode = websocketpp::frame::opcode::text;
  bool droppable = false;   // pose, tables: a slow browser may skip them
  bool voxels = false;      // voxel delta: a slow browser needs a resync instead
};

}  // namespace

struct GroundServer::Impl {
  Options options;
  WsServer server;
  std::thread thread;
  std::atomic<bool> running{false};
  std::atomic<size_t> clients{0};
  std::atomic<uint64_t> messages_sent{0};
  uint16_t bound_port = 0;
  std::promise<void> loop_done;

  // Connections: touched only on the server thread.
  struct Client {
    bool needs_resync = false;
  };
  std::map<Hdl, Client, std::owner_less<Hdl>> connections;

  // Latest state: guarded by state_mutex (publishers run on any thread).
  mutable std::mutex state_mutex;
  VoxelSet voxels;
  double voxel_size = 0;
  bool have_pose = false;
  Pose pose;
  std::vector<std::array<float, 3>> trajectory;
  std::vector<Vec3> raw_path, smoothed_path;
  bool have_goal = false;
  Vec3 goal;
  json stats, planner;
  uint64_t generation = 0;
  std::vector<GoalRequest> goals;
  GoalCallback goal_callback;

  explicit Impl(Options o) : options(std::move(o)) {}

  // --- messages ------------------------------------------------------------------------
  std::string pose_message(bool append) const {
    return json{{"type", "pose"},
                {"t", pose.t},
                {"p", {pose.position.x, pose.position.y, pose.position.z}},
                {"q", pose.orientation},
                {"append", append}}
        .dump();
  }
  std::string path_message() const {
    return json{{"type", "path"}, {"raw", points_json(raw_path)}, {"smoothed", points_json(smoothed_path)}}.dump();
  }
  std::string goal_message(const std::string& source) const {
    return json{{"type", "goal"}, {"p", {goal.x, goal.y, goal.z}}, {"source", source}}.dump();
  }
  std::string full_voxel_message() const {
    std::vector<std::array<float, 3>> all;
    all.reserve(voxels.size());
    for (const auto& [k, c] : voxels) all.push_back(c);
    return encode_voxel_frame(VoxelFrame::kFull, static_cast<float>(voxel_size), generation, all, {});
  }

  /// Everything a newly connected (or resynchronising) browser needs, under state_mutex.
  std::vector<Outgoing> snapshot() const {
    std::vector<Outgoing> out;
    out.push_back({json{{"type", "hello"}, {"name", options.name}, {"generation", generation},
                        {"frame", "map"}, {"protocol", 1}}
                       .dump()});
    out.push_back({full_voxel_message(), websocketpp::frame::opcode::binary});
    json traj = json::array();
    for (const auto& p : trajectory) traj.push_back(p);
    out.push_back({json{{"type", "trajectory"}, {"points", traj}}.dump()});
    if (have_pose) out.push_back({pose_message(false)});
    out.push_back({path_message()});
    if (have_goal) out.push_back({goal_message("server")});
    if (!stats.is_null()) out.push_back({json{{"type", "stats"}, {"components", stats}}.dump()});
    if (!planner.is_null()) out.push_back({json{{"type", "planner"}, {"status", planner}}.dump()});
    return out;
  }

  // --- server thread -------------------------------------------------------------------
  void send(Hdl hdl, const Outgoing& m) {
    websocketpp::lib::error_code ec;
    server.send(hdl, m.payload, m.opcode, ec);
    if (!ec) ++messages_sent;
  }

  void broadcast(const Outgoing& m) {
    for (auto& [hdl, client] : connections) {
      websocketpp::lib::error_code ec;
      auto con = server.get_con_from_hdl(hdl, ec);
      if (ec) continue;
      const bool congested = con->get_buffered_amount() > options.max_buffered_bytes;
      if (congested) {
        if (m.voxels) client.needs_resync = true;
        if (m.droppable || m.voxels) continue;
      } else if (client.needs_resync) {
        client.needs_resync = false;
        std::vector<Outgoing> snap;
        {
          std::lock_guard<std::mutex> lock(state_mutex);
          snap = snapshot();
        }
        for (const auto& s : snap) send(hdl, s);
        if (m.voxels) continue;  // the snapshot already holds it
      }
      send(hdl, m);
    }
  }

  /// Queues a broadcast on the server thread (publishers call this from their own threads).
  void post(Outgoing m) {
    if (!running) return;
    asio::post(server.get_io_service(), [this, m = std::move(m)] { broadcast(m); });
  }

  void on_open(Hdl hdl) {
    connections[hdl] = Client{};
    clients = connections.size();
    std::vector<Outgoing> snap;
    {
      std::lock_guard<std::mutex> lock(state_mutex);
      snap = snapshot();
    }
    for (const auto& s : snap) send(hdl, s);
  }

  void on_close(Hdl hdl) {
    connections.erase(hdl);
    clients = connections.size();
  }

  void reply_error(Hdl hdl, const std::string& message) {
    send(hdl, {json{{"type", "error"}, {"message", message}}.dump()});
  }

  void on_message(Hdl hdl, WsServer::message_ptr msg) {
    KLOG_DEBUG("ground", "browser message: " << msg->get_payload().substr(0, 200));
    if (msg->get_opcode() != websocketpp::frame::opcode::text) return reply_error(hdl, "expected a JSON text frame");
    json j = json::parse(msg->get_payload(), nullptr, /*allow_exceptions=*/false);
    if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
      return reply_error(hdl, "message must be a JSON object with a \"type\"");
    if (j["type"] != "set_goal") return reply_error(hdl, "unknown message type " + j["type"].dump());
    Vec3 g;
    for (auto [key, dst] : {std::pair<const char*, double*>{"x", &g.x}, {"y", &g.y}, {"z", &g.z}}) {
      if (!j.contains(key) || !j[key].is_number()) return reply_error(hdl, std::string("set_goal: ") + key + " missing or not a number");
      *dst = j[key].get<double>();
    }
    if (!finite(g) || std::abs(g.x) > 1e6 || std::abs(g.y) > 1e6 || std::abs(g.z) > 1e6)
      return reply_error(hdl, "set_goal: coordinates must be finite and within 1e6 m");
    GoalCallback callback;
    std::string goal_text;
    {
      std::lock_guard<std::mutex> lock(state_mutex);
      goals.push_back({g.x, g.y, g.z, unix_now()});
      goal = g;
      have_goal = true;
      callback = goal_callback;
      goal_text = goal_message("ui");
    }
    broadcast({goal_text});
    if (callback) callback(g.x, g.y, g.z);
  }

  void on_http(Hdl hdl) {
    auto con = server.get_con_from_hdl(hdl);
    std::string resource = con->get_resource();
    const auto q = resource.find_first_of("?#");
    if (q != std::string::npos) resource.resize(q);
    con->append_header("Cache-Control", "no-cache");
    // websocketpp closes the socket after each HTTP response; say so, or keep-alive clients
    // (Node's fetch) reuse a dead connection.
    con->append_header("Connection", "close");
    if (resource == "/api/goals") {
      json a = json::array();
      {
        std::lock_guard<std::mutex> lock(state_mutex);
        for (const auto& g : goals) a.push_back({{"x", g.x}, {"y", g.y}, {"z", g.z}, {"t", g.received_unix_s}});
      }
      con->append_header("Content-Type", "application/json");
      con->set_body(a.dump());
      con->set_status(websocketpp::http::status_code::ok);
      return;
    }
    if (resource == "/api/state") {
      const ServerState s = public_state();
      con->append_header("Content-Type", "application/json");
      con->set_body(json{{"voxels", s.voxels}, {"voxel_size", s.voxel_size},
                         {"trajectory_points", s.trajectory_points}, {"raw_path_points", s.raw_path_points},
                         {"smoothed_path_points", s.smoothed_path_points}, {"clients", s.clients},
                         {"generation", s.generation}}
                        .dump());
      con->set_status(websocketpp::http::status_code::ok);
      return;
    }
    if (resource.empty() || resource == "/") resource = "/index.html";
    // Only plain relative paths below web_root: no "..", no backslashes, no NULs.
    const bool safe = resource.find("..") == std::string::npos && resource.find('\\') == std::string::npos &&
                      resource.find('\0') == std::string::npos && resource[0] == '/';
    const fs::path file = fs::path(options.web_root) / resource.substr(1);
    std::error_code fec;
    if (!safe || !fs::is_regular_file(file, fec)) {
      con->set_status(websocketpp::http::status_code::not_found);
      con->append_header("Content-Type", "text/plain");
      con->set_body("404 not found: " + resource + "\n");
      return;
    }
    std::ifstream in(file, std::ios::binary);
    std::ostringstream body;
    body << in.rdbuf();
    con->append_header("Content-Type", content_type(file.extension().string()));
    con->set_body(body.str());
    con->set_status(websocketpp::http::status_code::ok);
  }

  ServerState public_state() const {
    std::lock_guard<std::mutex> lock(state_mutex);
    ServerState s;
    s.voxels = voxels.size();
    s.voxel_size = voxel_size;
    s.trajectory_points = trajectory.size();
    s.raw_path_points = raw_path.size();
    s.smoothed_path_points = smoothed_path.size();
    s.clients = clients;
    s.generation = generation;
    s.messages_sent = messages_sent;
    return s;
  }

  void shutdown_on_loop() {
    websocketpp::lib::error_code ec;
    server.stop_listening(ec);
    for (auto& [hdl, client] : connections) server.close(hdl, websocketpp::close::status::going_away, "server stopping", ec);
  }
};

GroundServer::GroundServer(Options options) : impl_(std::make_unique<Impl>(std::move(options))) {}

GroundServer::~GroundServer() { stop(); }

void GroundServer::start() {
  Impl& m = *impl_;
  if (m.running) return;
  if (m.options.web_root.empty() || !fs::is_regular_file(fs::path(m.options.web_root) / "index.html"))
    throw InputError(m.options.web_root.empty() ? "<web_root>" : m.options.web_root, "web_root",
                     "no index.html in the ground-station web root");
  m.server.clear_access_channels(websocketpp::log::alevel::all);
  // Transport errors of vanished browsers are expected; websocketpp would print them to stderr.
  m.server.clear_error_channels(websocketpp::log::elevel::all);
  m.server.init_asio();
  m.server.set_reuse_addr(true);
  m.server.set_open_handshake_timeout(5000);
  m.server.set_close_handshake_timeout(1000);
  m.server.set_open_handler([&m](Hdl h) { m.on_open(h); });
  m.server.set_close_handler([&m](Hdl h) { m.on_close(h); });
  m.server.set_fail_handler([&m](Hdl h) { m.on_close(h); });
  m.server.set_message_handler([&m](Hdl h, WsServer::message_ptr msg) { m.on_message(h, msg); });
  m.server.set_http_handler([&m](Hdl h) { m.on_http(h); });
  websocketpp::lib::error_code ec;
  const auto address = asio::ip::make_address(m.options.bind_address, ec);
  if (ec) throw std::runtime_error("ground server: bad bind address " + m.options.bind_address);
  m.server.listen(asio::ip::tcp::endpoint(address, m.options.port), ec);
  if (ec)
    throw std::runtime_error("ground server: cannot listen on " + m.options.bind_address + ":" +
                             std::to_string(m.options.port) + ": " + ec.message());
  m.server.start_accept(ec);
  if (ec) throw std::runtime_error("ground server: accept failed: " + ec.message());
  m.bound_port = m.server.get_local_endpoint(ec).port();
  m.loop_done = std::promise<void>();
  m.running = true;
  m.thread = std::thread([&m] {
    try {
      m.server.run();
    } catch (const std::exception& e) {
      KLOG_ERROR("ground", "server loop: " << e.what());
    }
    m.loop_done.set_value();
  });
  KLOG_INFO("ground", "serving " << m.options.web_root << " on port " << m.bound_port);
}

void GroundServer::stop() {
  Impl& m = *impl_;
  if (!m.running.exchange(false)) return;
  auto done = m.loop_done.get_future();
  asio::post(m.server.get_io_service(), [&m] { m.shutdown_on_loop(); });
  // Browsers normally acknowledge the close within milliseconds; one that never does (or an
  // HTTP keep-alive) must not hang shutdown, so force the loop to end after a grace period.
  if (done.wait_for(std::chrono::seconds(3)) != std::future_status::ready) m.server.stop();
  m.thread.join();
  m.connections.clear();
  m.clients = 0;
}

bool GroundServer::running() const { return impl_->running; }
uint16_t GroundServer::port() const { return impl_->bound_port; }

void GroundServer::publish_voxels(const std::vector<std::array<float, 3>>& occupied, double voxel_size) {
  Impl& m = *impl_;
  if (!(voxel_size > 0) || !std::isfinite(voxel_size))
    throw std::invalid_argument("publish_voxels: voxel_size must be > 0");
  std::string frame;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    VoxelSet next = make_voxel_set(occupied, voxel_size);
    if (voxel_size != m.voxel_size) {
      m.voxels = std::move(next);
      m.voxel_size = voxel_size;
      frame = m.full_voxel_message();
    } else {
      std::vector<std::array<float, 3>> added, removed;
      diff_voxel_sets(m.voxels, next, &added, &removed);
      if (added.empty() && removed.empty()) return;
      m.voxels = std::move(next);
      frame = encode_voxel_frame(VoxelFrame::kDelta, static_cast<float>(voxel_size), m.generation, added, removed);
    }
  }
  m.post({std::move(frame), websocketpp::frame::opcode::binary, false, true});
}

void GroundServer::publish_voxel_delta(const std::vector<std::array<float, 3>>& added,
                                       const std::vector<std::array<float, 3>>& removed, double voxel_size) {
  Impl& m = *impl_;
  if (!(voxel_size > 0) || !std::isfinite(voxel_size))
    throw std::invalid_argument("publish_voxel_delta: voxel_size must be > 0");
  std::string frame;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    if (voxel_size != m.voxel_size) {
      m.voxels.clear();
      m.voxel_size = voxel_size;
    }
    std::vector<std::array<float, 3>> really_added, really_removed;
    apply_voxel_delta(m.voxels, voxel_size, added, removed, &really_added, &really_removed);
    if (really_added.empty() && really_removed.empty()) return;
    frame = encode_voxel_frame(VoxelFrame::kDelta, static_cast<float>(voxel_size), m.generation, really_added,
                               really_removed);
  }
  m.post({std::move(frame), websocketpp::frame::opcode::binary, false, true});
}

void GroundServer::publish_pose(const Pose& pose) {
  Impl& m = *impl_;
  if (!finite(pose.position) || !std::isfinite(pose.t)) throw std::invalid_argument("publish_pose: non-finite pose");
  bool restarted = false;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    restarted = m.have_pose && pose.t < m.pose.t;
  }
  if (restarted) {
    KLOG_INFO("ground", "pose time went backwards (" << pose.t << "): data source restarted, resetting");
    reset();
  }
  std::string text;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    const std::array<float, 3> p{static_cast<float>(pose.position.x), static_cast<float>(pose.position.y),
                                 static_cast<float>(pose.position.z)};
    bool append = m.trajectory.empty();
    if (!append) {
      const auto& q = m.trajectory.back();
      const double d = std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
      append = d >= m.options.trajectory_min_step_m;
    }
    if (append) {
      m.trajectory.push_back(p);
      if (m.trajectory.size() > m.options.max_trajectory_points)
        m.trajectory.erase(m.trajectory.begin(), m.trajectory.begin() + static_cast<std::ptrdiff_t>(
                                                                          m.trajectory.size() / 10 + 1));
    }
    m.pose = pose;
    m.have_pose = true;
    text = m.pose_message(append);
  }
  m.post({std::move(text), websocketpp::frame::opcode::text, true, false});
}

void GroundServer::publish_path(const std::vector<Vec3>& raw, const std::vector<Vec3>& smoothed) {
  Impl& m = *impl_;
  for (const auto* path : {&raw, &smoothed})
    for (const auto& p : *path)
      if (!finite(p)) throw std::invalid_argument("publish_path: non-finite point");
  std::string text;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    m.raw_path = raw;
    m.smoothed_path = smoothed;
    text = m.path_message();
  }
  m.post({std::move(text)});
}

void GroundServer::publish_goal(const Vec3& goal) {
  Impl& m = *impl_;
  if (!finite(goal)) throw std::invalid_argument("publish_goal: non-finite goal");
  std::string text;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    m.goal = goal;
    m.have_goal = true;
    text = m.goal_message("server");
  }
  m.post({std::move(text)});
}

void GroundServer::publish_stats(const json& components) {
  Impl& m = *impl_;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    m.stats = components;
  }
  m.post({json{{"type", "stats"}, {"components", components}}.dump(), websocketpp::frame::opcode::text, true});
}

void GroundServer::publish_planner_status(const json& status) {
  Impl& m = *impl_;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    m.planner = status;
  }
  m.post({json{{"type", "planner"}, {"status", status}}.dump(), websocketpp::frame::opcode::text, true});
}

void GroundServer::reset() {
  Impl& m = *impl_;
  uint64_t generation;
  {
    std::lock_guard<std::mutex> lock(m.state_mutex);
    m.voxels.clear();
    m.trajectory.clear();
    m.raw_path.clear();
    m.smoothed_path.clear();
    m.have_pose = m.have_goal = false;
    m.stats = json();
    m.planner = json();
    generation = ++m.generation;
  }
  m.post({json{{"type", "reset"}, {"generation", generation}}.dump()});
}

void GroundServer::set_goal_callback(GoalCallback callback) {
  std::lock_guard<std::mutex> lock(impl_->state_mutex);
  impl_->goal_callback = std::move(callback);
}


std::vector<GoalRequest> GroundServer::received_goals() const {
  std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->goals;
}

ServerState GroundServer::state() const { return impl_->public_state(); }

}  // namespace kestrel::ground
