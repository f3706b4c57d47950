#pragma once
// A blocking client of the control socket, for the `handeye` CLI and the tests: connect, call a
// method and wait for its reply (notifications that arrive meanwhile are kept for next_message),
// read notifications. Every wait has a timeout.
#include "handeye/common/errors.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <deque>
#include <optional>
#include <stdexcept>
#include <string>

namespace handeye::rpc {

// handeyed is not there (no socket file, connection refused), or not ours to reach (permission
// denied: `permission_denied()`, a matter of the socket's group, not of the daemon).
class NoDaemonError : public NetworkError {
 public:
  explicit NoDaemonError(const std::string& message, int system_errno = 0)
      : NetworkError(message), errno_(system_errno) {}
  bool permission_denied() const;

 private:
  int errno_;
};

// The daemon answered with a JSON-RPC error.
// handeye::Error, spelled out: jsonrpc.h has an rpc::Error (the wire's error object).
class CallError : public handeye::Error {
 public:
  CallError(int code, const std::string& message, nlohmann::json data)
      : handeye::Error(ErrorKind::remote, message), code_(code), data_(std::move(data)) {}
  int code() const { return code_; }
  const nlohmann::json& data() const { return data_; }
  std::string kind() const { return data_.is_object() ? data_.value("kind", "") : ""; }

 private:
  int code_;
  nlohmann::json data_;
};

class Client {
 public:
  // Throws NoDaemonError.
  explicit Client(const std::string& socket_path, std::chrono::milliseconds timeout = std::chrono::seconds(10));
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // The result, or throws CallError (error reply), std::runtime_error (timeout, connection lost).
  nlohmann::json call(const std::string& method, const nlohmann::json& params = nullptr);
  // Sends one raw line (a newline is added) and returns nothing; for tests and `handeye call`.
  void send_line(const std::string& line);
  // The next line from the daemon as JSON (a reply or a notification); nullopt on timeout.
  // Throws std::runtime_error when the connection is closed.
  std::optional<nlohmann::json> next_message(std::chrono::milliseconds timeout);
  // The next raw line; nullopt on timeout; throws when closed.
  std::optional<std::string> next_line(std::chrono::milliseconds timeout);

  void set_timeout(std::chrono::milliseconds timeout) { timeout_ = timeout; }
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
  std::chrono::milliseconds timeout_;
  std::string buffer_;
  std::size_t scanned_ = 0;             // the first bytes of buffer_, known to hold no newline
  std::deque<nlohmann::json> pending_;  // notifications read while waiting for a reply
  std::int64_t next_id_ = 1;
};

}  // namespace handeye::rpc
