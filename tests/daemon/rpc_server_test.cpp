// The control socket over a real Unix socket: framing, the 1 MiB limit, concurrency, a stuck
// client, subscriptions, peer credentials, the socket file's mode and stale files.

#include "handeye/common/errors.h"
#include "handeye/rpc/client.h"
#include "handeye/rpc/server.h"

#include <gtest/gtest.h>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/use_awaitable.hpp>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <optional>
#include <thread>

namespace handeye::rpc {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  auto dir = fs::temp_directory_path() / ("handeye_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A raw socket for what the blocking client would not do (stall, split, never read).
int raw_connect(const std::string& path) {
  int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strcpy(a.sun_path, path.c_str());
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = temp_dir("rpc_server");
    path = (dir / "s.sock").string();
    dispatcher.add("echo", [](const json& params, const Caller&) -> boost::asio::awaitable<json> { co_return params; });
    dispatcher.add("whoami", [](const json&, const Caller& c) -> boost::asio::awaitable<json> {
      co_return json{{"pid", c.pid}, {"uid", c.uid}, {"gid", c.gid}, {"client", c.client_id}};
    });
    dispatcher.add("sleep", [](const json& params, const Caller&) -> boost::asio::awaitable<json> {
      boost::asio::steady_timer t(co_await boost::asio::this_coro::executor,
                                  std::chrono::milliseconds(params.value("ms", 100)));
      co_await t.async_wait(boost::asio::use_awaitable);
      co_return "slept";
    });
    dispatcher.add("bulk", [](const json& params, const Caller&) -> boost::asio::awaitable<json> {
      co_return std::string(params.value("bytes", std::size_t{0}), 'b');
    });
    dispatcher.add("subscribe", [this](const json& params, const Caller& c) -> boost::asio::awaitable<json> {
      co_return server->subscribe(c.client_id, object_params(params).value("topics", std::vector<std::string>{}));
    });
  }
  void start(ServerOptions options = {}) {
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

TEST_F(ServerTest, CallsAndSocketMode) {
  start();
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 0777, 0660u);
  Client client(path);
  EXPECT_EQ(client.call("echo", {{"a", 1}}), json({{"a", 1}}));
  try {
    client.call("nope");
    FAIL();
  } catch (const CallError& e) {
    EXPECT_EQ(e.code(), -32601);
  }
}

TEST_F(ServerTest, PeerCredentialsAreThoseOfTheClientProcess) {
  start();
  Client client(path);
  const auto who = client.call("whoami");
  EXPECT_EQ(who["pid"], ::getpid());
  EXPECT_EQ(who["uid"], static_cast<int>(::getuid()));
  EXPECT_EQ(who["gid"], static_cast<int>(::getgid()));
}

TEST_F(ServerTest, LinesSplitAtEveryByteMergedAndCrLf) {
  start();
  const int fd = raw_connect(path);
  ASSERT_GE(fd, 0);
  const std::string two =
      "{\"jsonrpc\":\"2.0\",\"method\":\"echo\",\"params\":[1],\"id\":1}\r\n\n  \n"
      "{\"jsonrpc\":\"2.0\",\"method\":\"echo\",\"params\":[2],\"id\":2}\n";
  for (char c : two) {
    ASSERT_EQ(::send(fd, &c, 1, MSG_NOSIGNAL), 1);
  }
  std::string got;
  char buf[4096];
  while (std::count(got.begin(), got.end(), '\n') < 2) {
    const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
    ASSERT_GT(n, 0);
    got.append(buf, static_cast<std::size_t>(n));
  }
  EXPECT_EQ(got, "{\"id\":1,\"jsonrpc\":\"2.0\",\"result\":[1]}\n{\"id\":2,\"jsonrpc\":\"2.0\",\"result\":[2]}\n");
  ::close(fd);
}

TEST_F(ServerTest, OversizedLineIsRefusedAndTheConnectionClosed) {
  ServerOptions options;
  options.max_line_bytes = 1 << 20;
  start(options);
  Client client(path);
  // Exactly the limit is fine.
  const std::string filler(options.max_line_bytes - 60, 'x');
  const std::string at_limit = "{\"jsonrpc\":\"2.0\",\"method\":\"echo\",\"params\":[\"" + filler + "\"],\"id\":1}";
  ASSERT_LE(at_limit.size(), options.max_line_bytes);
  client.send_line(at_limit);
  auto reply = client.next_message(10s);
  ASSERT_TRUE(reply);
  EXPECT_EQ((*reply)["result"][0].get<std::string>().size(), filler.size());

  const int fd = raw_connect(path);
  const std::string huge(options.max_line_bytes + 10, 'y');  // no newline at all
  std::size_t sent = 0;
  while (sent < huge.size()) {
    const ssize_t n = ::send(fd, huge.data() + sent, huge.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server may close before we are done
    sent += static_cast<std::size_t>(n);
  }
  std::string got;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::recv(fd, buf, sizeof(buf), 0);
    if (n <= 0) break;  // closed by the server
    got.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  ASSERT_FALSE(got.empty());
  const auto error = json::parse(got.substr(0, got.find('\n')));
  EXPECT_EQ(error["error"]["code"], -32600);
  EXPECT_EQ(error["error"]["data"]["kind"], "line_too_long");
  // The server lives on.
  EXPECT_EQ(client.call("echo", {1}), json({1}));
}

TEST_F(ServerTest, SixtyFourConcurrentClientsAndALongCallDelaysNobody) {
  ServerOptions options;
  options.max_clients = 65;  // the slow one and 64 more
  start(options);
  Client slow(path);
  slow.send_line(R"({"jsonrpc":"2.0","method":"sleep","params":{"ms":1500},"id":"slow"})");
  std::vector<std::unique_ptr<Client>> clients;
  for (int i = 0; i < 64; ++i) clients.push_back(std::make_unique<Client>(path));
  const auto t0 = std::chrono::steady_clock::now();
  std::atomic<int> ok{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 64; ++i) {
    threads.emplace_back([&, i] {
      try {
        for (int k = 0; k < 20; ++k) {
          if (clients[i]->call("echo", {i, k}) == json({i, k})) ++ok;
        }
      } catch (const std::exception& e) {
        ADD_FAILURE() << "client " << i << ": " << e.what();
      }
    });
  }
  for (auto& t : threads) t.join();
  const auto elapsed = std::chrono::steady_clock::now() - t0;
  EXPECT_EQ(ok, 64 * 20);
  EXPECT_LT(elapsed, 1500ms) << "the echo calls waited for the slow one";
  EXPECT_EQ(on_loop([&] { return server->stats().clients; }), 65u);
  auto slow_reply = slow.next_message(5s);
  ASSERT_TRUE(slow_reply);
  EXPECT_EQ((*slow_reply)["result"], "slept");
}

TEST_F(ServerTest, ClientsOverTheLimitAreRefusedWithAnError) {
  ServerOptions options;
  options.max_clients = 3;
  start(options);
  std::vector<std::unique_ptr<Client>> clients;
  for (int i = 0; i < 3; ++i) {
    clients.push_back(std::make_unique<Client>(path));
    clients.back()->call("echo", {i});
  }
  Client extra(path);
  auto refusal = extra.next_message(5s);
  ASSERT_TRUE(refusal);
  EXPECT_EQ((*refusal)["error"]["code"], -32008);
  EXPECT_EQ((*refusal)["error"]["data"]["kind"], "too_many_clients");
  clients.pop_back();
  // The slot frees once the server has seen the close.
  bool admitted = false;
  for (int attempt = 0; attempt < 50 && !admitted; ++attempt) {
    std::this_thread::sleep_for(20ms);
    try {
      Client again(path, 1s);
      admitted = again.call("echo", {9}) == json({9});
    } catch (const std::exception&) {
    }
  }
  EXPECT_TRUE(admitted);
}

// A client over the limit that sends its request a little after connecting (as any client
// does, between connect() and send()) still reads the -32008: the server, having answered, reads
// what the client sends before it closes; closing at once made the client's send fail (EPIPE)
// and it never read the reply.
TEST_F(ServerTest, AClientOverTheLimitThatSendsAfterTheRefusalStillReadsIt) {
  ServerOptions options;
  options.max_clients = 1;
  start(options);
  Client first(path);
  first.call("echo", {1});
  const int fd = raw_connect(path);
  ASSERT_GE(fd, 0);
  std::this_thread::sleep_for(200ms);  // the refusal is written by now
  const std::string request = R"({"jsonrpc":"2.0","method":"echo","id":7,"params":[1]})"
                              "\n";
  ASSERT_EQ(::send(fd, request.data(), request.size(), MSG_NOSIGNAL), static_cast<ssize_t>(request.size()))
      << "the send failed: " << std::strerror(errno);
  std::string received;
  char chunk[4096];
  for (ssize_t n = 0; (n = ::recv(fd, chunk, sizeof(chunk), 0)) > 0;)
    received.append(chunk, static_cast<std::size_t>(n));
  ::close(fd);
  const json refusal = json::parse(received.substr(0, received.find('\n')));
  EXPECT_EQ(refusal["error"]["code"], -32008) << received;
  EXPECT_EQ(on_loop([&] { return server->stats().refused; }), 1u);
}

TEST_F(ServerTest, StuckSubscriberDropsItsOwnLinesAndDelaysNoOne) {
  ServerOptions options;
  options.queue_capacity = 8;
  options.write_timeout = 2s;
  start(options);
  // The stuck one subscribes and then never reads.
  const int stuck = raw_connect(path);
  const std::string sub = "{\"jsonrpc\":\"2.0\",\"method\":\"subscribe\",\"id\":1}\n";
  ASSERT_EQ(::send(stuck, sub.data(), sub.size(), MSG_NOSIGNAL), static_cast<ssize_t>(sub.size()));
  Client watcher(path);
  watcher.call("subscribe", {{"topics", {"run.progress"}}});
  std::this_thread::sleep_for(100ms);
  const std::string payload(60000, 'p');  // 8 queued lines overfill the stuck client's socket buffer
  for (int i = 0; i < 200; ++i) {
    boost::asio::post(io, [&, i] { server->notify("run.progress", {{"k", i}, {"pad", payload}}); });
  }
  // The watcher receives them in order (its own queue may drop when it is slower than the loop).
  int last = -1, received = 0;
  while (last < 199) {
    auto m = watcher.next_message(5s);
    ASSERT_TRUE(m) << "watcher starved after " << received;
    if (!m->contains("method")) continue;
    const int k = (*m)["params"]["k"];
    EXPECT_GT(k, last);
    last = k;
    ++received;
  }
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(watcher.call("echo", {1}), json({1}));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
  const auto stats = on_loop([&] { return server->stats(); });
  EXPECT_GT(stats.dropped_lines, 0u) << "the stuck client's queue must have dropped";
  EXPECT_EQ(stats.clients, 2u);
  // After write_timeout the stuck client is closed.
  std::this_thread::sleep_for(2500ms);
  EXPECT_GE(on_loop([&] { return server->stats().write_timeouts; }), 1u);
  ::close(stuck);
}

TEST_F(ServerTest, ASlowButSteadyReaderOfALongReplyIsServed) {
  ServerOptions options;
  options.write_timeout = 300ms;
  start(options);
  const int fd = raw_connect(path);
  ASSERT_GE(fd, 0);
  // A 2 MB reply read 64 kB every 20 ms: about 0.65 s in all, longer than write_timeout, but the
  // client never stops taking bytes, so it is not the stuck client the timeout is for. (The
  // socket wakes its writer only once most of its buffer is read, ~4 reads here.)
  const std::string request = R"({"jsonrpc":"2.0","method":"bulk","id":1,"params":{"bytes":2000000}})"
                              "\n";
  ASSERT_EQ(::send(fd, request.data(), request.size(), MSG_NOSIGNAL), static_cast<ssize_t>(request.size()));
  std::string received;
  char chunk[65536];
  while (received.find('\n') == std::string::npos) {
    std::this_thread::sleep_for(20ms);
    const ssize_t n = ::recv(fd, chunk, sizeof(chunk), 0);
    ASSERT_GT(n, 0) << "closed after " << received.size() << " bytes";
    received.append(chunk, static_cast<std::size_t>(n));
  }
  const json reply = json::parse(received.substr(0, received.find('\n')));
  EXPECT_EQ(reply["result"].get<std::string>().size(), 2000000u);
  EXPECT_EQ(on_loop([&] { return server->stats().write_timeouts; }), 0u);
  ::close(fd);
}

TEST_F(ServerTest, SubscriptionsAreChecked) {
  start();
  Client client(path);
  try {
    client.call("subscribe", {{"topics", {"run.progress", "bogus"}}});
    FAIL();
  } catch (const CallError& e) {
    EXPECT_EQ(e.code(), -32602);
    EXPECT_EQ(e.data()["field"], "params.topics[1]");
  }
  EXPECT_EQ(client.call("subscribe"), json({"device.state", "run.finished", "run.progress"}));
  boost::asio::post(io, [&] { server->notify("device.state", {{"device", "sensor"}}); });
  auto m = client.next_message(2s);
  ASSERT_TRUE(m);
  EXPECT_EQ((*m)["method"], "device.state");
  EXPECT_FALSE(m->contains("id"));
}

TEST(ServerFile, StaleSocketReplacedLiveOneAndOtherFilesRefused) {
  auto dir = temp_dir("rpc_server_file");
  const auto path = (dir / "s.sock").string();
  boost::asio::io_context io;
  Dispatcher dispatcher;
  {
    // A socket file nobody listens on: what a killed daemon leaves.
    int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strcpy(a.sun_path, path.c_str());
    ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    ::close(fd);
  }
  Server first(io, dispatcher);
  EXPECT_NO_THROW(first.bind(path));
  Server second(io, dispatcher);
  try {
    second.bind(path);
    FAIL();
  } catch (const BusyError& e) {
    EXPECT_NE(std::string(e.what()).find("another server is listening"), std::string::npos) << e.what();
  }
  first.stop();
  EXPECT_FALSE(fs::exists(path)) << "stop removes the socket file it created";
  std::ofstream(dir / "plain") << "x";
  Server third(io, dispatcher);
  EXPECT_THROW(third.bind((dir / "plain").string()), InputError);
  EXPECT_TRUE(fs::exists(dir / "plain"));
  fs::remove_all(dir);
}

TEST(ClientErrors, NoDaemon) {
  EXPECT_THROW(Client("/nonexistent/handeyed.sock"), NoDaemonError);
}

// A caller that polls with a zero timeout (a test reading a capture between status calls) must
// get a long line however slowly its own clock runs: each call takes what the socket has ready.
// The line is long enough (48 MB) that searching it from its start at every read takes longer
// than a millisecond, which used to end each call before it read a byte, for ever.
TEST(ClientReads, AZeroTimeoutTakesWhatIsReadyHoweverLongTheLineSoFar) {
  const auto dir = temp_dir("rpc_client_reads");
  const auto path = (dir / "s.sock").string();
  const int listener = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strcpy(a.sun_path, path.c_str());
  ASSERT_EQ(::bind(listener, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
  ASSERT_EQ(::listen(listener, 1), 0);
  Client client(path);
  const int peer = ::accept(listener, nullptr, nullptr);
  ASSERT_GE(peer, 0);
  constexpr std::size_t kLineBytes = 48u << 20;
  std::thread writer([peer] {
    const std::string line = std::string(kLineBytes, 'x') + "\n";
    std::size_t sent = 0;
    while (sent < line.size()) {
      const ssize_t n = ::send(peer, line.data() + sent, line.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return;
      sent += static_cast<std::size_t>(n);
    }
  });
  std::optional<std::string> line;
  const auto give_up = std::chrono::steady_clock::now() + 20s;
  int calls = 0;
  while (!line && std::chrono::steady_clock::now() < give_up) {
    line = client.next_line(0ms);
    ++calls;
    if (!line) std::this_thread::sleep_for(1ms);
  }
  ::shutdown(peer, SHUT_RDWR);
  writer.join();
  ::close(peer);
  ::close(listener);
  fs::remove_all(dir);
  ASSERT_TRUE(line) << "no line after " << calls << " calls of next_line(0 ms)";
  EXPECT_EQ(line->size(), kLineBytes);
}

// The control socket cannot be locked: a server full of idle clients still serves the methods
// that stop things (and status) to a new client, refuses the rest with the -32008 reply (not a
// reset), and closes clients that stay idle past idle_timeout (not subscribers, not a client whose
// request is still running).
class ServerLimits : public ServerTest {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    for (const char* method : {"calibration.cancel", "robot.stop", "status"}) {
      dispatcher.add(method, [method](const json&, const Caller&) -> boost::asio::awaitable<json> {
        co_return json{{"served", method}};
      });
    }
  }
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
  EXPECT_EQ(idle.front()->call("echo", {{"still", "served"}}), json({{"still", "served"}}));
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
