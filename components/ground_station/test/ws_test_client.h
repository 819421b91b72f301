// Test helpers shared by ground_test and the live-mode integration test: a websocketpp client
// that records every frame, and a blocking HTTP/1.0 GET.
#pragma once
#ifndef ASIO_STANDALONE
#define ASIO_STANDALONE
#endif
#include <gtest/gtest.h>

#include <websocketpp/client.hpp>
#include <websocketpp/config/asio_no_tls_client.hpp>

#include <array>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "kestrel/ground_station/voxel_frame.h"

namespace kestrel::ground::test_util {
using nlohmann::json;
using namespace std::chrono_literals;

/// A WebSocket client that records every frame it receives.
class TestClient {
 public:
  using Client = websocketpp::client<websocketpp::config::asio_client>;
  struct Frame {
    bool binary;
    std::string payload;
  };

  explicit TestClient(uint16_t port) {
    client_.clear_access_channels(websocketpp::log::alevel::all);
    client_.clear_error_channels(websocketpp::log::elevel::all);
    client_.init_asio();
    client_.set_message_handler([this](websocketpp::connection_hdl, Client::message_ptr m) {
      std::lock_guard<std::mutex> lock(mutex_);
      frames_.push_back({m->get_opcode() == websocketpp::frame::opcode::binary, m->get_payload()});
      cv_.notify_all();
    });
    client_.set_open_handler([this](websocketpp::connection_hdl) {
      std::lock_guard<std::mutex> lock(mutex_);
      open_ = true;
      cv_.notify_all();
    });
    client_.set_close_handler([this](websocketpp::connection_hdl h) {
      std::lock_guard<std::mutex> lock(mutex_);
      close_code_ = client_.get_con_from_hdl(h)->get_remote_close_code();
      closed_ = true;
      cv_.notify_all();
    });
    websocketpp::lib::error_code ec;
    auto con = client_.get_connection("ws://127.0.0.1:" + std::to_string(port) + "/ws", ec);
    EXPECT_FALSE(ec) << ec.message();
    hdl_ = con->get_handle();
    client_.connect(con);
    thread_ = std::thread([this] { client_.run(); });
    std::unique_lock<std::mutex> lock(mutex_);
    EXPECT_TRUE(cv_.wait_for(lock, 5s, [this] { return open_; })) << "connection did not open";
  }
  ~TestClient() {
    close();
    if (thread_.joinable()) thread_.join();
  }
  void send(const std::string& text) {
    websocketpp::lib::error_code ec;
    client_.send(hdl_, text, websocketpp::frame::opcode::text, ec);
    EXPECT_FALSE(ec);
  }
  void close() {
    websocketpp::lib::error_code ec;
    client_.close(hdl_, websocketpp::close::status::normal, "bye", ec);
  }
  /// Drops the TCP connection without a close handshake (a browser tab being killed).
  void drop() {
    websocketpp::lib::error_code ec;
    auto con = client_.get_con_from_hdl(hdl_, ec);
    if (!ec) con->terminate(ec);
  }
  /// Waits until a frame satisfies `pred`; returns it.
  std::optional<Frame> wait_for(const std::function<bool(const Frame&)>& pred, std::chrono::milliseconds t = 5s) {
    std::unique_lock<std::mutex> lock(mutex_);
    std::optional<Frame> found;
    cv_.wait_for(lock, t, [&] {
      for (; seen_ < frames_.size(); ++seen_)
        if (pred(frames_[seen_])) {
          found = frames_[seen_++];
          return true;
        }
      return false;
    });
    return found;
  }
  std::optional<json> wait_json(const std::string& type, std::chrono::milliseconds t = 5s) {
    auto f = wait_for([&](const Frame& f) { return !f.binary && json::parse(f.payload).value("type", "") == type; }, t);
    if (!f) return std::nullopt;
    return json::parse(f->payload);
  }
  std::optional<DecodedVoxelFrame> wait_voxels(std::chrono::milliseconds t = 5s) {
    auto f = wait_for([](const Frame& f) { return f.binary; }, t);
    if (!f) return std::nullopt;
    return decode_voxel_frame(f->payload);
  }
  bool wait_closed(std::chrono::milliseconds t, int* code) {
    std::unique_lock<std::mutex> lock(mutex_);
    const bool ok = cv_.wait_for(lock, t, [this] { return closed_; });
    *code = close_code_;
    return ok;
  }

 private:
  Client client_;
  websocketpp::connection_hdl hdl_;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<Frame> frames_;
  size_t seen_ = 0;
  bool open_ = false, closed_ = false;
  int close_code_ = 0;
};

/// Minimal blocking HTTP/1.0 GET; returns status code and body.
inline std::pair<int, std::string> http_get(uint16_t port, const std::string& target) {
  asio::io_context io;
  asio::ip::tcp::socket socket(io);
  socket.connect({asio::ip::make_address("127.0.0.1"), port});
  const std::string req = "GET " + target + " HTTP/1.0\r\nHost: localhost\r\n\r\n";
  asio::write(socket, asio::buffer(req));
  std::string response;
  std::array<char, 4096> buf;
  asio::error_code ec;
  for (size_t n; (n = socket.read_some(asio::buffer(buf), ec)) > 0 || !ec;) response.append(buf.data(), n);
  const int status = response.size() > 12 ? std::stoi(response.substr(9, 3)) : 0;
  const auto body = response.find("\r\n\r\n");
  return {status, body == std::string::npos ? "" : response.substr(body + 4)};
}


}  // namespace kestrel::ground::test_util
