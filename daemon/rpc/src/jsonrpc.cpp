#include "handeye/rpc/jsonrpc.h"

namespace handeye::rpc {
namespace {

using nlohmann::json;

// Deeper values are refused before parsing: the parser copes, but every later recursive walk
// (dump, comparison) of an attacker's 1 MiB of brackets would not.
constexpr int kMaxDepth = 64;
constexpr std::size_t kMaxBatch = 1024;

json invalid_request(const json& id, const std::string& message, const std::string& field = {}) {
  json data = {{"kind", "invalid_request"}};
  if (!field.empty()) data["field"] = field;
  return make_error(id, Error{kInvalidRequest, message, std::move(data)});
}

// Depth of brackets outside strings; enough to refuse pathological nesting cheaply.
int max_depth(std::string_view text) {
  int depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"')
      in_string = true;
    else if (c == '[' || c == '{')
      deepest = std::max(deepest, ++depth);
    else if (c == ']' || c == '}')
      --depth;
  }
  return deepest;
}

bool valid_id(const json& id) {
  return id.is_string() || id.is_number() || id.is_null();
}

}  // namespace

std::string kind_name(ServerError e) {
  switch (e) {
    case ServerError::busy:
      return "busy";
    case ServerError::device_unavailable:
      return "device_unavailable";
    case ServerError::motion_not_allowed:
      return "motion_not_allowed";
    case ServerError::outside_limits:
      return "outside_limits";
    case ServerError::not_found:
      return "not_found";
    case ServerError::device_error:
      return "device_error";
    case ServerError::timeout:
      return "timeout";
    case ServerError::run_failed:
      return "run_failed";
    case ServerError::too_many_clients:
      return "too_many_clients";
    case ServerError::shutting_down:
      return "shutting_down";
    case ServerError::plan_error:
      return "plan_error";
    case ServerError::stopped:
      return "stopped";
  }
  return "server_error";
}

RpcException invalid_params(const std::string& field, const std::string& message) {
  return RpcException(Error{kInvalidParams,
                            field.empty() ? message : field + ": " + message,
                            {{"kind", "invalid_params"}, {"field", field}}});
}

RpcException server_error(ServerError code, const std::string& message, json extra) {
  json data = extra.is_object() ? std::move(extra) : json::object();
  data["kind"] = kind_name(code);
  return RpcException(Error{static_cast<int>(code), message, std::move(data)});
}

Entry parse_request(const json& value) {
  if (!value.is_object()) return invalid_request(nullptr, "a request must be an object");
  const auto id_it = value.find("id");
  const bool has_id = id_it != value.end();
  // An id of the wrong type cannot be echoed: the reply carries null, as the spec says.
  const json reply_id = has_id && valid_id(*id_it) ? *id_it : json(nullptr);
  if (has_id && !valid_id(*id_it)) return invalid_request(nullptr, "id must be a string, a number or null", "id");

  const auto version = value.find("jsonrpc");
  if (version == value.end()) return invalid_request(reply_id, "missing member \"jsonrpc\": \"2.0\"", "jsonrpc");
  if (!version->is_string() || version->get_ref<const std::string&>() != "2.0") {
    return invalid_request(reply_id, "jsonrpc must be the string \"2.0\"", "jsonrpc");
  }
  const auto method = value.find("method");
  if (method == value.end()) return invalid_request(reply_id, "missing member \"method\"", "method");
  if (!method->is_string()) return invalid_request(reply_id, "method must be a string", "method");
  const auto params = value.find("params");
  if (params != value.end() && !params->is_object() && !params->is_array()) {
    return invalid_request(reply_id, "params must be an object or an array", "params");
  }
  for (auto it = value.begin(); it != value.end(); ++it) {
    const auto& key = it.key();
    if (key != "jsonrpc" && key != "method" && key != "params" && key != "id") {
      return invalid_request(reply_id, "unknown member \"" + key + "\"", key);
    }
  }
  Request request;
  request.notification = !has_id;
  request.id = reply_id;
  request.method = method->get<std::string>();
  request.params = params == value.end() ? json(nullptr) : *params;
  return request;
}

ParsedLine parse_line(std::string_view line) {
  ParsedLine parsed;
  if (max_depth(line) > kMaxDepth) {
    parsed.entries.emplace_back(
        invalid_request(nullptr, "nesting deeper than " + std::to_string(kMaxDepth) + " levels"));
    return parsed;
  }
  json value = json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
  if (value.is_discarded()) {
    // Say where, since a person typing into socat reads this.
    std::string where;
    try {
      const json again = json::parse(line.begin(), line.end());
      (void)again;
    } catch (const json::exception& e) {  // parse_error, or out_of_range for a number that overflows
      where = e.what();
    }
    parsed.entries.emplace_back(
        make_error(nullptr, Error{kParseError, "parse error: " + where, {{"kind", "parse_error"}}}));
    return parsed;
  }
  if (value.is_array()) {
    if (value.empty()) {
      parsed.entries.emplace_back(invalid_request(nullptr, "empty batch"));
      return parsed;
    }
    if (value.size() > kMaxBatch) {
      parsed.entries.emplace_back(invalid_request(
          nullptr, "batch of " + std::to_string(value.size()) + " requests; at most " + std::to_string(kMaxBatch)));
      return parsed;
    }
    parsed.batch = true;
    for (const auto& member : value) parsed.entries.push_back(parse_request(member));
    return parsed;
  }
  parsed.entries.push_back(parse_request(value));
  return parsed;
}

json make_result(const json& id, json result) {
  return {{"jsonrpc", "2.0"}, {"result", std::move(result)}, {"id", id}};
}

json make_error(const json& id, const Error& error) {
  json e = {{"code", error.code}, {"message", error.message}};
  if (!error.data.is_null()) e["data"] = error.data;
  return {{"jsonrpc", "2.0"}, {"error", std::move(e)}, {"id", id}};
}

json make_notification(const std::string& method, json params) {
  json n = {{"jsonrpc", "2.0"}, {"method", method}};
  if (!params.is_null()) n["params"] = std::move(params);
  return n;
}

std::optional<std::string> assemble_reply(bool batch, const std::vector<std::optional<json>>& replies) {
  if (!batch) {
    if (replies.empty() || !replies.front()) return std::nullopt;
    return to_line(*replies.front());
  }
  json array = json::array();
  for (const auto& r : replies) {
    if (r) array.push_back(*r);
  }
  if (array.empty()) return std::nullopt;
  return to_line(array);
}

std::string to_line(const json& value) {
  return value.dump(-1, ' ', false, json::error_handler_t::replace);
}

}  // namespace handeye::rpc
