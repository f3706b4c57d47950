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
    } catch (const JsonError& e) {
      // Handlers read params with JsonObjectReader(params, "params"): the path names the field.
      const std::string field = e.path().empty() ? "params" : e.path();
      error = Error{kInvalidParams, e.what(), {{"kind", "invalid_params"}, {"field", field}}};
    } catch (const std::exception& e) {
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
