// The control socket cannot be locked: a server full of idle clients still serves the methods
// that stop things (and status) to a new client, refuses the rest with the -32008 reply (not a
// reset), and closes clients that stay idle past idle_timeout (not subscribers, not a client whose
// request is still running).

#include "handeye/rpc/client.h"
#include "handeye/rpc/server.h"

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <future>
#include <thread>

namespace handeye::rpc {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

class ServerLimits : public ::testing::Test {
 protected:
  void SetUp() override {
    // Short: a Unix socket path has at most 107 bytes.
    dir = fs::temp_directory_path() / ("handeye_limits_" + std::to_string(::getpid()) + "_" +
                                       std::to_string(::testing::UnitTest::GetInstance()->current_test_info()->line()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    path = (dir / "s.sock").string();
    for (const char* method : {"calibration.cancel", "robot.stop", "status", "echo"}) {
      dispatcher.add(method, [method](const json&, const Caller&) -> boost::asio::awaitable<json> {
        co_return json{{"served", method}};
      });
    }
    dispatcher.add("sleep", [](const json& params, const Caller&) -> boost::asio::awaitable<json> {
      boost::asio::steady_timer t(co_await boost::asio::this_coro::executor,
                                  std::chrono::milliseconds(params.value("ms", 100)));
      co_await t.async_wait(boost::asio::use_awaitable);
      co_return "slept";
    });
    dispatcher.add("subscribe", [this](const json&, const Caller& c) -> boost::asio::awaitable<json> {
      co_return server->subscribe(c.client_id, {});
    });
  }
  void start(ServerOptions options) {
    server = std::make_unique<Server>(io, dispatcher, options);
    server->bind(path);
    server->start();
    thread = std::thread([this] { io.run(); });
  }
  void TearDown() override {
    if (server) {
      std::promise<void> done;
      boost::asio::post(io, [&] {
        server->stop();
        done.set_value();
      });
      done.get_future().wait();
      work.reset();
      io.stop();
    }
    if (thread.joinable()) thread.join();
    server.reset();
    fs::remove_all(dir);
  }
  template <class F>
  auto on_loop(F f) {
    std::promise<decltype(f())> p;
    boost::asio::post(io, [&] { p.set_value(f()); });
    return p.get_future().get();
  }

  boost::asio::io_context io;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work{io.get_executor()};
  Dispatcher dispatcher;
  std::unique_ptr<Server> server;
  std::thread thread;
  fs::path dir;
  std::string path;
};

TEST_F(ServerLimits, AFullServerStillServesCancelStopAndStatusAndRefusesTheRestWithItsMessage) {
  ServerOptions options;
  options.max_clients = 4;
  options.served_when_full = {"calibration.cancel", "robot.stop", "status"};
  start(options);
  // Four idle clients hold every slot (each call proves the server took it).
  std::vector<std::unique_ptr<Client>> idle;
  for (int i = 0; i < 4; ++i) {
    idle.push_back(std::make_unique<Client>(path));
    idle.back()->call("echo");
  }
  for (const std::string method : {"calibration.cancel", "robot.stop", "status"}) {
    Client full(path, 5s);
    EXPECT_EQ(full.call(method), json({{"served", method}})) << method;
  }
  // Anything else: the -32008 reply to the request (its id), after the request was written.
  Client refused(path, 5s);
  try {
    refused.call("echo");
    ADD_FAILURE() << "echo served over the limit";
  } catch (const CallError& e) {
    EXPECT_EQ(e.code(), -32008);
    EXPECT_EQ(e.kind(), "too_many_clients");
    EXPECT_NE(std::string(e.what()).find("too many clients (4"), std::string::npos) << e.what();
  }
  // A raw line: the reply carries the request's id, then the server closes (an orderly end).
  Client raw(path, 5s);
  raw.send_line(R"({"jsonrpc":"2.0","method":"calibration.start","id":"x7"})");
  const auto reply = raw.next_message(5s);
  ASSERT_TRUE(reply);
  EXPECT_EQ((*reply)["id"], "x7");
  EXPECT_EQ((*reply)["error"]["code"], -32008);
  EXPECT_THROW(raw.next_message(5s), std::runtime_error);  // closed
  const auto stats = on_loop([&] { return server->stats(); });
  EXPECT_EQ(stats.served_over_limit, 3u);
  EXPECT_EQ(stats.refused, 2u);
  EXPECT_EQ(stats.clients, 4u);
  // The idle clients were never disturbed.
  EXPECT_EQ(idle.front()->call("echo"), json({{"served", "echo"}}));
}

TEST_F(ServerLimits, AnIdleClientIsClosedAfterTheTimeoutButNotASubscriberOrAWaitingCaller) {
  ServerOptions options;
  options.idle_timeout = 300ms;
  start(options);
  Client subscriber(path, 5s);
  subscriber.call("subscribe");
  Client waiting(path, 5s);
  waiting.send_line(R"({"jsonrpc":"2.0","method":"sleep","params":{"ms":900},"id":1})");
  const auto t0 = std::chrono::steady_clock::now();
  Client idle(path, 5s);
  // The event: the server closes the idle connection (next_message throws on end of stream).
  bool closed = false;
  try {
    idle.next_message(5s);
  } catch (const std::runtime_error&) {
    closed = true;
  }
  const auto closed_after = std::chrono::steady_clock::now() - t0;
  ASSERT_TRUE(closed) << "the idle client was not closed within 5 s";
  EXPECT_GE(closed_after, 300ms);
  std::printf("[ figures  ] idle client closed %.0f ms after it connected (idle_timeout 300 ms)\n",
              std::chrono::duration<double, std::milli>(closed_after).count());
  // The caller whose request runs longer than the timeout gets its reply.
  const auto slept = waiting.next_message(5s);
  ASSERT_TRUE(slept);
  EXPECT_EQ((*slept)["result"], "slept");
  // The subscriber, silent for longer than the timeout by now, still gets notifications.
  on_loop([&] {
    server->notify("run.progress", {{"k", 1}});
    return 0;
  });
  const auto note = subscriber.next_message(5s);
  ASSERT_TRUE(note);
  EXPECT_EQ((*note)["method"], "run.progress");
  EXPECT_EQ(on_loop([&] { return server->stats().idle_closed; }), 1u);
}

}  // namespace
}  // namespace handeye::rpc
