// JSON-RPC 2.0 conformance of the pure layer and the dispatcher: every error code, batches,
// notifications, the examples of the specification.

#include "handeye/rpc/jsonrpc.h"
#include "handeye/common/json_reader.h"
#include "handeye/common/run_blocking.h"
#include "handeye/rpc/dispatch.h"

#include <gtest/gtest.h>

#include <functional>
#include <stdexcept>
#include <vector>

namespace handeye::rpc {
namespace {

using nlohmann::json;

class DispatcherTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dispatcher.add("subtract", [](const json& params, const Caller&) -> boost::asio::awaitable<json> {
      if (params.is_array()) co_return params.at(0).get<int>() - params.at(1).get<int>();
      JsonObjectReader r(object_params(params), "params");
      double minuend = 0, subtrahend = 0;
      r.read("minuend", minuend);
      r.read("subtrahend", subtrahend);
      r.finish();
      co_return minuend - subtrahend;
    });
    dispatcher.add("notify_hello", [this](const json&, const Caller&) -> boost::asio::awaitable<json> {
      ++hellos;
      co_return nullptr;
    });
    dispatcher.add("busy", [](const json&, const Caller&) -> boost::asio::awaitable<json> {
      throw server_error(ServerError::busy, "a run is going", {{"run", "r1"}});
      co_return nullptr;
    });
    dispatcher.add("crash", [](const json&, const Caller&) -> boost::asio::awaitable<json> {
      throw std::runtime_error("boom");
      co_return nullptr;
    });
  }
  // nullopt when no reply was sent.
  std::optional<json> call(const std::string& line) {
    auto text = run_blocking(io, dispatcher.handle_line(line, Caller{}));
    if (!text) return std::nullopt;
    EXPECT_EQ(text->find('\n'), std::string::npos) << "a reply must be one line";
    return json::parse(*text);
  }
  boost::asio::io_context io;
  Dispatcher dispatcher;
  int hellos = 0;
};

TEST_F(DispatcherTest, PositionalAndNamedParams) {
  EXPECT_EQ(*call(R"({"jsonrpc":"2.0","method":"subtract","params":[42,23],"id":1})"),
            json::parse(R"({"jsonrpc":"2.0","result":19,"id":1})"));
  auto r = call(R"({"jsonrpc":"2.0","method":"subtract","params":{"subtrahend":23,"minuend":42},"id":"a"})");
  EXPECT_EQ((*r)["result"], 19.0);
  EXPECT_EQ((*r)["id"], "a");
}

TEST_F(DispatcherTest, NotificationsGetNoReplyEvenOnError) {
  EXPECT_FALSE(call(R"({"jsonrpc":"2.0","method":"notify_hello","params":[7]})"));
  EXPECT_EQ(hellos, 1);
  EXPECT_FALSE(call(R"({"jsonrpc":"2.0","method":"foobar"})"));
  EXPECT_FALSE(call(R"({"jsonrpc":"2.0","method":"busy"})"));
}

TEST_F(DispatcherTest, NullIdIsARequestNotANotification) {
  auto r = call(R"({"jsonrpc":"2.0","method":"notify_hello","id":null})");
  ASSERT_TRUE(r);
  EXPECT_TRUE((*r)["id"].is_null());
  EXPECT_TRUE(r->contains("result"));
}

TEST_F(DispatcherTest, MethodNotFound) {
  auto r = call(R"({"jsonrpc":"2.0","method":"foobar","id":"1"})");
  EXPECT_EQ((*r)["error"]["code"], -32601);
  EXPECT_EQ((*r)["error"]["data"]["method"], "foobar");
  EXPECT_EQ((*r)["id"], "1");
}

TEST_F(DispatcherTest, ParseErrorHasNullId) {
  auto r = call(R"({"jsonrpc":"2.0","method":"foobar,"params":"bar","baz])");
  EXPECT_EQ((*r)["error"]["code"], -32700);
  EXPECT_TRUE((*r)["id"].is_null());
  EXPECT_EQ((*r)["error"]["data"]["kind"], "parse_error");
  EXPECT_EQ((*call("\xff\xfe garbage"))["error"]["code"], -32700);
  EXPECT_EQ((*call(""))["error"]["code"], -32700);
  EXPECT_EQ((*call(R"({"jsonrpc":"2.0","method":"x","id":1} trailing)"))["error"]["code"], -32700);
}

// Found by daemon_rpc_fuzzer: nlohmann reports a number beyond double as out_of_range, not as a
// parse_error; it once escaped parse_line and terminated the daemon.
TEST_F(DispatcherTest, NumberOverflowIsAParseError) {
  auto r = call(R"({"jsonrpc":"2.0","method":"status","params":{"x":1e999},"id":1})");
  EXPECT_EQ((*r)["error"]["code"], -32700);
  EXPECT_NE((*r)["error"]["message"].get<std::string>().find("number overflow"), std::string::npos)
      << (*r)["error"]["message"];
  EXPECT_EQ((*call("[[5555555555555555555555555555555555555555555555555e555555555555555]]"))["error"]["code"], -32700);
}

TEST_F(DispatcherTest, InvalidRequests) {
  auto code_of = [&](const std::string& line) { return (*call(line))["error"]["code"].get<int>(); };
  auto field_of = [&](const std::string& line) { return (*call(line))["error"]["data"]["field"].get<std::string>(); };
  EXPECT_EQ(code_of(R"({"jsonrpc":"2.0","method":1,"params":"bar"})"), -32600);
  EXPECT_EQ(field_of(R"({"jsonrpc":"2.0","method":1,"id":1})"), "method");
  EXPECT_EQ(field_of(R"({"jsonrpc":"1.0","method":"x","id":1})"), "jsonrpc");
  EXPECT_EQ(field_of(R"({"method":"x","id":1})"), "jsonrpc");
  EXPECT_EQ(field_of(R"({"jsonrpc":"2.0","id":1})"), "method");
  EXPECT_EQ(field_of(R"({"jsonrpc":"2.0","method":"x","params":5,"id":1})"), "params");
  EXPECT_EQ(field_of(R"({"jsonrpc":"2.0","method":"x","id":{"a":1}})"), "id");
  EXPECT_EQ(field_of(R"({"jsonrpc":"2.0","method":"x","id":1,"param":{}})"), "param");
  EXPECT_EQ(code_of("42"), -32600);
  EXPECT_EQ(code_of("\"text\""), -32600);
  // The id of an invalid request is echoed when it can be.
  EXPECT_EQ((*call(R"({"jsonrpc":"1.0","method":"x","id":7})"))["id"], 7);
  EXPECT_TRUE((*call(R"({"jsonrpc":"2.0","method":"x","id":[1]})"))["id"].is_null());
}

TEST_F(DispatcherTest, TooDeepIsRefused) {
  const std::string deep = std::string(100, '[') + std::string(100, ']');
  EXPECT_EQ((*call(deep))["error"]["code"], -32600);
  // Brackets inside strings do not count.
  auto r = call(
      R"({"jsonrpc":"2.0","method":"foobar","id":"[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[["})");
  EXPECT_EQ((*r)["error"]["code"], -32601);
}

TEST_F(DispatcherTest, InvalidParamsNameTheField) {
  auto r = call(R"({"jsonrpc":"2.0","method":"subtract","params":{"minuend":"x"},"id":3})");
  EXPECT_EQ((*r)["error"]["code"], -32602);
  EXPECT_EQ((*r)["error"]["data"]["field"], "params.minuend");
  EXPECT_EQ((*r)["error"]["message"], "params.minuend: expected a number, got a string");
  r = call(R"({"jsonrpc":"2.0","method":"subtract","params":{"minuendd":1},"id":3})");
  EXPECT_EQ((*r)["error"]["data"]["field"], "params.minuendd");
  EXPECT_EQ((*r)["error"]["message"], "params.minuendd: unknown key");
}

TEST_F(DispatcherTest, ServerErrorsCarryKind) {
  auto r = call(R"({"jsonrpc":"2.0","method":"busy","id":3})");
  EXPECT_EQ((*r)["error"]["code"], -32000);
  EXPECT_EQ((*r)["error"]["data"]["kind"], "busy");
  EXPECT_EQ((*r)["error"]["data"]["run"], "r1");
  r = call(R"({"jsonrpc":"2.0","method":"crash","id":4})");
  EXPECT_EQ((*r)["error"]["code"], -32603);
  EXPECT_EQ((*r)["error"]["data"]["kind"], "internal");
}

// The one mapping of handeye::Error kinds to codes (docs/json-rpc.md, "Errors"): one request of
// each kind, through the dispatcher as a handler's throw reaches it.
TEST_F(DispatcherTest, EveryErrorKindHasItsCode) {
  struct Case {
    const char* name;
    std::function<void()> fail;
    int code;
    const char* kind;
  };
  const std::vector<Case> cases = {
      {"network", [] { throw NetworkError("the robot is gone"); }, -32001, "device_unavailable"},
      {"timeout", [] { throw TimeoutError("no answer in 2 s"); }, -32006, "timeout"},
      {"protocol", [] { throw ProtocolError("bad frame"); }, -32005, "device_error"},
      {"command", [] { throw CommandError(7, "refused"); }, -32005, "device_error"},
      {"limit", [] { throw handeye::Error(ErrorKind::limit, "outside the workspace"); }, -32003, "outside_limits"},
      {"input", [] { throw InputError("count: expected a number"); }, -32602, "invalid_params"},
      {"json_input", [] { throw JsonError("params.count", "expected a number"); }, -32602, "invalid_params"},
      {"busy", [] { throw BusyError("a calibration run is going"); }, -32000, "busy"},
      {"remote", [] { throw handeye::Error(ErrorKind::remote, "the other side refused"); }, -32007, "run_failed"},
      {"storage", [] { throw StorageError("/var/lib/handeyed: no space left"); }, -32007, "run_failed"},
      {"plan", [] { throw handeye::Error(ErrorKind::plan, "pose 3 is outside the workspace"); }, -32010, "plan_error"},
      {"bug", [] { throw std::logic_error("a bug"); }, -32603, "internal"},
  };
  for (const auto& c : cases) {
    dispatcher.add(c.name, [fail = c.fail](const json&, const Caller&) -> boost::asio::awaitable<json> {
      fail();
      co_return nullptr;
    });
    const auto r = call(json{{"jsonrpc", "2.0"}, {"method", c.name}, {"id", 1}}.dump());
    ASSERT_TRUE(r) << c.name;
    EXPECT_EQ((*r)["error"]["code"], c.code) << c.name;
    EXPECT_EQ((*r)["error"]["data"]["kind"], c.kind) << c.name;
  }
  // What the kinds carry besides their code: a command's own code, the params' field.
  auto r = call(R"({"jsonrpc":"2.0","method":"command","id":2})");
  EXPECT_EQ((*r)["error"]["data"]["code"], 7);
  EXPECT_EQ((*r)["error"]["message"], "refused");
  r = call(R"({"jsonrpc":"2.0","method":"json_input","id":3})");
  EXPECT_EQ((*r)["error"]["data"]["field"], "params.count");
  r = call(R"({"jsonrpc":"2.0","method":"input","id":4})");
  EXPECT_FALSE((*r)["error"]["data"].contains("field")) << "no field is named when the error names none";
  // A handler that adds to data keeps the kind's code.
  const auto e = error_of(TimeoutError("late"), {{"device", "sensor"}});
  EXPECT_EQ(e.code, -32006);
  EXPECT_EQ(e.data["device"], "sensor");
  EXPECT_EQ(e.data["kind"], "timeout");
}

TEST_F(DispatcherTest, ServerErrorCodesStayInTheirRange) {
  for (int code = -32000; code >= -32011; --code) {
    const auto e = server_error(static_cast<ServerError>(code), "x").error();
    EXPECT_LE(e.code, -32000);
    EXPECT_GE(e.code, -32099);
    EXPECT_NE(e.data["kind"], "server_error") << code;
  }
}

TEST_F(DispatcherTest, BatchOfTheSpecification) {
  auto r = call(R"([
    {"jsonrpc": "2.0", "method": "subtract", "params": [42,23], "id": "1"},
    {"jsonrpc": "2.0", "method": "notify_hello", "params": [7]},
    {"jsonrpc": "2.0", "method": "subtract", "params": [42,23], "id": "2"},
    {"foo": "boo"},
    {"jsonrpc": "2.0", "method": "foo.get", "params": {"name": "myself"}, "id": "5"},
    {"jsonrpc": "2.0", "method": "get_data", "id": "9"}])");
  ASSERT_TRUE(r->is_array());
  ASSERT_EQ(r->size(), 5u);
  EXPECT_EQ((*r)[0]["result"], 19);
  EXPECT_EQ((*r)[1]["result"], 19);
  EXPECT_EQ((*r)[2]["error"]["code"], -32600);
  EXPECT_EQ((*r)[3]["error"]["code"], -32601);
  EXPECT_EQ((*r)[4]["error"]["code"], -32601);
  EXPECT_EQ(hellos, 1);
}

TEST_F(DispatcherTest, BatchEdgeCases) {
  auto r = call("[]");
  ASSERT_TRUE(r->is_object()) << "an empty batch gets one error, not an array";
  EXPECT_EQ((*r)["error"]["code"], -32600);
  r = call("[1]");
  ASSERT_TRUE(r->is_array());
  EXPECT_EQ((*r)[0]["error"]["code"], -32600);
  r = call("[1,2,3]");
  EXPECT_EQ(r->size(), 3u);
  EXPECT_FALSE(call(R"([{"jsonrpc":"2.0","method":"notify_hello"},{"jsonrpc":"2.0","method":"notify_hello"}])"))
      << "a batch of notifications gets nothing back";
  EXPECT_EQ(hellos, 2);
  r = call(R"([{"jsonrpc":"2.0","method":"subtract","params":[1,2],"id":1}, {"jsonrpc":"2.0","method":"x",)");
  EXPECT_EQ((*r)["error"]["code"], -32700) << "a broken batch is a parse error as a whole";
}

TEST(JsonRpc, RepliesAreCompactLinesEvenWithBadUtf8) {
  const auto line = to_line(make_error(1, Error{-32000, std::string("bad \xff byte"), nullptr}));
  EXPECT_EQ(line.find('\n'), std::string::npos);
  EXPECT_TRUE(json::accept(line));
  EXPECT_EQ(to_line(make_notification("run.progress", {{"k", 1}})),
            R"({"jsonrpc":"2.0","method":"run.progress","params":{"k":1}})");
}

TEST(JsonRpc, ObjectParamsRefusesArrays) {
  try {
    (void)object_params(json::array({1}));
    FAIL();
  } catch (const RpcException& e) {
    EXPECT_EQ(e.error().code, -32602);
    EXPECT_EQ(e.error().data["field"], "params");
  }
  EXPECT_TRUE(object_params(nullptr).is_object());
}

}  // namespace
}  // namespace handeye::rpc
