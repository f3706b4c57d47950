// libFuzzer target: one line from a control-socket client through the JSON-RPC 2.0 layer.
// Whatever the bytes, parsing never crashes and every reply is valid one-line JSON.
#include "handeye/rpc/jsonrpc.h"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  const auto parsed = handeye::rpc::parse_line(line);
  if (parsed.entries.empty()) std::abort();
  std::vector<std::optional<nlohmann::json>> replies;
  for (const auto& entry : parsed.entries) {
    if (const auto* request = std::get_if<handeye::rpc::Request>(&entry)) {
      // What a handler would echo back: the id and the params.
      replies.push_back(request->notification ? std::nullopt
                                              : std::optional(handeye::rpc::make_result(request->id, request->params)));
    } else {
      replies.push_back(std::get<nlohmann::json>(entry));
    }
  }
  if (const auto text = handeye::rpc::assemble_reply(parsed.batch, replies)) {
    if (text->find('\n') != std::string::npos) std::abort();
    if (!nlohmann::json::accept(*text)) std::abort();
  }
  return 0;
}
