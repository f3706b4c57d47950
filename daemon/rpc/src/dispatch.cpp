#include "handeye/rpc/dispatch.h"

#include "handeye/common/json_reader.h"

#include <spdlog/spdlog.h>

namespace handeye::rpc {

using nlohmann::json;

std::string Caller::describe() const {
  return "client " + std::to_string(client_id) + " (pid " + std::to_string(pid) + " uid " + std::to_string(uid) +
         " gid " + std::to_string(gid) + ")";
}

void Dispatcher::add(std::string method, Handler handler) {
  handlers_[std::move(method)] = std::move(handler);
}

std::vector<std::string> Dispatcher::methods() const {
  std::vector<std::string> names;
  for (const auto& [name, handler] : handlers_) names.push_back(name);
  return names;
}

namespace {

ServerError server_code(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::network:
      return ServerError::device_unavailable;
    case ErrorKind::timeout:
      return ServerError::timeout;
    case ErrorKind::protocol:
    case ErrorKind::command:
      return ServerError::device_error;
    case ErrorKind::limit:
      return ServerError::outside_limits;
    case ErrorKind::busy:
      return ServerError::busy;
    case ErrorKind::storage:
    case ErrorKind::remote:
      return ServerError::run_failed;
    case ErrorKind::plan:
      return ServerError::plan_error;
    case ErrorKind::input:
      break;  // not a server error: -32602
  }
  return ServerError::run_failed;
}

}  // namespace

Error error_of(const handeye::Error& e, json extra) {
  json data = extra.is_object() ? std::move(extra) : json::object();
  if (e.kind() == ErrorKind::input) {
    data["kind"] = "invalid_params";
    // Handlers read params with JsonObjectReader(params, "params"): the path names the field.
    if (const auto* json_error = dynamic_cast<const JsonError*>(&e))
      data["field"] = json_error->path().empty() ? "params" : json_error->path();
    return Error{kInvalidParams, e.what(), std::move(data)};
  }
  if (const auto* command = dynamic_cast<const CommandError*>(&e)) data["code"] = command->code();
  const ServerError code = server_code(e.kind());
  data["kind"] = kind_name(code);
  return Error{static_cast<int>(code), e.what(), std::move(data)};
}

RpcException rpc_exception(const handeye::Error& e, json extra) {
  return RpcException(error_of(e, std::move(extra)));
}

const json& object_params(const json& params) {
  static const json empty = json::object();
  if (params.is_null()) return empty;
  if (!params.is_object()) throw invalid_params("params", "expected an object of named parameters");
  return params;
}

boost::asio::awaitable<std::optional<json>> Dispatcher::handle(const Request& request, const Caller& caller) const {
  std::optional<Error> error;
  json result;
  const auto it = handlers_.find(request.method);
  if (it == handlers_.end()) {
    error = Error{kMethodNotFound,
                  "unknown method \"" + request.method + "\"",
                  {{"kind", "method_not_found"}, {"method", request.method}}};
  } else {
    try {
      result = co_await it->second(request.params, caller);
    } catch (const RpcException& e) {
      error = e.error();
    } catch (const handeye::Error& e) {
      error = error_of(e);
    } catch (const std::exception& e) {
      // Not an error anything throws on purpose: a bug, logged as one.
      spdlog::error("{}: {} failed: {}", caller.describe(), request.method, e.what());
      error = Error{kInternalError, std::string("internal error: ") + e.what(), {{"kind", "internal"}}};
    }
  }
  if (request.notification) co_return std::nullopt;
  if (error) co_return make_error(request.id, *error);
  co_return make_result(request.id, std::move(result));
}

boost::asio::awaitable<std::optional<std::string>> Dispatcher::handle_line(std::string_view line,
                                                                           const Caller& caller) const {
  const ParsedLine parsed = parse_line(line);
  std::vector<std::optional<json>> replies;
  replies.reserve(parsed.entries.size());
  for (const auto& entry : parsed.entries) {
    if (const auto* request = std::get_if<Request>(&entry)) {
      replies.push_back(co_await handle(*request, caller));
    } else {
      replies.push_back(std::get<json>(entry));
    }
  }
  co_return assemble_reply(parsed.batch, replies);
}

}  // namespace handeye::rpc
