#pragma once
// The method table: a method name maps to a coroutine that takes the params and the caller and
// returns the result, or throws. The dispatcher is the control socket's one error boundary: an
// RpcException is sent as it is, a handeye::Error as the code of its kind (error_of, the table in
// docs/json-rpc.md), and anything else is a bug, reported as -32603 "internal error" and logged.
#include "handeye/common/errors.h"
#include "handeye/rpc/jsonrpc.h"

#include <boost/asio/awaitable.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>

namespace handeye::rpc {

// Who is asking (SO_PEERCRED of the connection), for the log of requests that move the robot.
struct Caller {
  std::uint64_t client_id = 0;
  int pid = -1;
  int uid = -1;
  int gid = -1;
  std::string describe() const;  // "client 3 (pid 1234 uid 1000 gid 1000)"
};

using Handler = std::function<boost::asio::awaitable<nlohmann::json>(const nlohmann::json& params, const Caller&)>;

class Dispatcher {
 public:
  void add(std::string method, Handler handler);
  bool has(const std::string& method) const { return handlers_.contains(method); }
  std::vector<std::string> methods() const;

  // The reply to one request (nullopt for a notification). Never throws.
  boost::asio::awaitable<std::optional<nlohmann::json>> handle(const Request& request, const Caller& caller) const;
  // All replies of one line, ready to send (nullopt: send nothing). Never throws.
  boost::asio::awaitable<std::optional<std::string>> handle_line(std::string_view line, const Caller& caller) const;

 private:
  std::map<std::string, Handler, std::less<>> handlers_;
};

// The error reply of a handeye::Error, by its kind: input -32602 (naming the field when it is a
// JsonError of the params), limit outside_limits, busy busy, network device_unavailable, timeout
// timeout, protocol and command device_error (a CommandError's code in data.code), storage and
// remote run_failed, plan plan_error. `extra` joins data ({"device": "robot"}).
Error error_of(const handeye::Error& error, nlohmann::json extra = nullptr);
// The same, to throw: a handler that adds to data (the device, the pose) and leaves the code to
// the kind.
RpcException rpc_exception(const handeye::Error& error, nlohmann::json extra = nullptr);

// Object params (null counts as {}); arrays are refused with -32602 since every method here
// takes named params.
const nlohmann::json& object_params(const nlohmann::json& params);

}  // namespace handeye::rpc
