#pragma once
// JSON-RPC 2.0 framing and validation, pure (no sockets): one line of text in, the requests it
// holds (or the error replies it earned) out; replies and notifications back to compact lines.
// The transport (rpc_server.h) and the method table (rpc_dispatch.h) build on this.
#include <nlohmann/json.hpp>

#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace handeye::rpc {

// The codes of the JSON-RPC 2.0 specification.
inline constexpr int kParseError = -32700;
inline constexpr int kInvalidRequest = -32600;
inline constexpr int kMethodNotFound = -32601;
inline constexpr int kInvalidParams = -32602;
inline constexpr int kInternalError = -32603;

// handeyed's own errors, -32000..-32099; each also carries a machine-readable data.kind.
enum class ServerError : int {
  busy = -32000,                // kind "busy": a calibration run (or another exclusive job) is going
  device_unavailable = -32001,  // kind "device_unavailable": the sensor or robot is not ready
  motion_not_allowed = -32002,  // kind "motion_not_allowed": manual motion disabled in the config
  outside_limits = -32003,      // kind "outside_limits": workspace or speed limit
  not_found = -32004,           // kind "not_found": no such run / no result yet
  device_error = -32005,        // kind "device_error": the device refused or failed the command
  timeout = -32006,             // kind "timeout": the device did not answer in time
  run_failed = -32007,          // kind "run_failed": the request's job could not be done
  too_many_clients = -32008,    // kind "too_many_clients": sent before closing a connection over the limit
  shutting_down = -32009,       // kind "shutting_down"
  plan_error = -32010,          // kind "plan_error": the pose plan cannot be made or leaves the workspace
  stopped = -32011,             // kind "stopped": robot.stop (or the daemon's stop) ended the motion
};
std::string kind_name(ServerError e);

// An error reply's "error" member.
struct Error {
  int code = kInternalError;
  std::string message;
  nlohmann::json data;  // null: left out of the reply
};

// Thrown by method handlers; the dispatcher turns it into the error reply.
class RpcException : public std::runtime_error {
 public:
  explicit RpcException(Error error) : std::runtime_error(error.message), error_(std::move(error)) {}
  const Error& error() const { return error_; }

 private:
  Error error_;
};

// -32602 naming the field ("params.speed_mm_s"), with data {"field": ..., "kind": "invalid_params"}.
RpcException invalid_params(const std::string& field, const std::string& message);
// A server error -32000..-32099 with data {"kind": ..., ...extra}.
RpcException server_error(ServerError code, const std::string& message, nlohmann::json extra = nullptr);

// Its implicit default constructor is noexcept, and of its members' constructors only
// nlohmann::json's has a throw: in a branch that a null value never takes. clang-tidy 14 reports
// it all the same (nlohmann's header suppresses the same finding on that constructor).
// NOLINTNEXTLINE(bugprone-exception-escape): a false positive, for the reason above
struct Request {
  nlohmann::json id;          // string, number or null; meaningless for notifications
  bool notification = false;  // no "id" member: no reply, whatever happens
  std::string method;
  nlohmann::json params;  // object, array, or null when absent
};

// One member of a line: either a valid request, or the error reply an invalid one gets.
using Entry = std::variant<Request, nlohmann::json>;

struct ParsedLine {
  bool batch = false;
  std::vector<Entry> entries;
};

// Parses one line (without its terminator). Never throws: a line that is not JSON gives one
// -32700 reply, an empty batch one -32600 reply, an invalid member its own -32600 reply.
ParsedLine parse_line(std::string_view line);

// Validates one decoded value as a request.
Entry parse_request(const nlohmann::json& value);

nlohmann::json make_result(const nlohmann::json& id, nlohmann::json result);
nlohmann::json make_error(const nlohmann::json& id, const Error& error);
nlohmann::json make_notification(const std::string& method, nlohmann::json params);

// The text to send for a line's replies (each member's reply, or nullopt for a notification):
// nothing when there is nothing to say, a single object, or an array for a batch. No newline.
std::optional<std::string> assemble_reply(bool batch, const std::vector<std::optional<nlohmann::json>>& replies);

// Compact one-line JSON; invalid UTF-8 in strings is replaced rather than thrown on.
std::string to_line(const nlohmann::json& value);

}  // namespace handeye::rpc
