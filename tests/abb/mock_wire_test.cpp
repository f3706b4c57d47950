// The mock controller on the wire, as an operator with nc would see it: merged and split
// requests, overlong lines, HELLO first, lower-case commands, TARGET/MOVE rules.
#include "handeye/abb/protocol.h"
#include "handeye/common/run_blocking.h"
#include "handeye/mock/abb_controller.h"

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/asio/write.hpp>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using namespace std::chrono_literals;
using testing::StartsWith;

namespace {

class RawSession {
 public:
  RawSession(asio::io_context& io, std::uint16_t port) : io_(io), socket_(io) {
    socket_.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  }
  void send(const std::string& bytes) { asio::write(socket_, asio::buffer(bytes)); }
  // The next line from the mock (the io_context runs the mock meanwhile).
  std::string line() {
    return handeye::run_blocking(io_, read_line());
  }

 private:
  asio::awaitable<std::string> read_line() {
    while (lines_.empty()) {
      std::array<char, 256> buf;
      asio::steady_timer guard(io_, 2s);
      guard.async_wait([this](boost::system::error_code ec) {
        if (!ec) socket_.close();
      });
      const auto n = co_await socket_.async_read_some(asio::buffer(buf), asio::use_awaitable);
      guard.cancel();
      framer_.feed(std::string_view(buf.data(), n), lines_);
    }
    auto text = lines_.front().text;
    lines_.erase(lines_.begin());
    co_return text;
  }

  asio::io_context& io_;
  tcp::socket socket_;
  handeye::abb::protocol::LineFramer framer_;
  std::vector<handeye::abb::protocol::LineFramer::Line> lines_;
};

}  // namespace

TEST(MockWire, AnswersMergedAndSplitRequests) {
  asio::io_context io;
  handeye::mock::MockAbbController mock(io.get_executor());
  RawSession s(io, mock.port());
  s.send("1 POSE\n");
  EXPECT_EQ(s.line(), "1 ERR 1 bad request: hello first");
  s.send("2 HELLO 1\n3 PING\n");
  EXPECT_EQ(s.line(), "2 OK HANDEYE 1 250.0 60.0");
  EXPECT_EQ(s.line(), "3 OK");
  s.send("4 PI");
  s.send("NG\r\n");
  EXPECT_EQ(s.line(), "4 OK");
  s.send("5 ping\n");
  EXPECT_EQ(s.line(), "5 OK");
  s.send(std::string(120, 'x') + "\n6 PING\n");
  EXPECT_EQ(s.line(), "0 ERR 1 bad request: line too long");
  EXPECT_EQ(s.line(), "6 OK");
  s.send("PING\n");
  EXPECT_EQ(s.line(), "0 ERR 1 bad request: bad id");
  s.send("7 FLY\n");
  EXPECT_EQ(s.line(), "7 ERR 1 bad request: unknown command");
}

TEST(MockWire, TargetAndMoveFollowTheDocument) {
  asio::io_context io;
  handeye::mock::MockAbbOptions options;
  options.time_scale = 50.0;
  handeye::mock::MockAbbController mock(io.get_executor(), options);
  RawSession s(io, mock.port());
  s.send("1 HELLO 2\n");
  EXPECT_THAT(s.line(), StartsWith("1 ERR 7"));
  s.send("1 HELLO 1\n");
  s.line();
  s.send("2 MOVE L 100\n");
  EXPECT_EQ(s.line(), "2 ERR 1 bad request: no target");
  s.send("3 TARGET 400 0 500 1 1 0 0\n");
  EXPECT_EQ(s.line(), "3 ERR 1 bad request: quaternion not unit");
  s.send("4 TARGET 400 0 500 0.707107 0 0.707107\n");
  EXPECT_EQ(s.line(), "4 ERR 1 bad request: TARGET takes 7 numbers");
  s.send("5 TARGET 900 0 500 0.707107 0 0.707107 0\n");
  EXPECT_EQ(s.line(), "5 ERR 4 outside workspace");
  s.send("6 TARGET 400 0 500 0.707107 0 0.707107 0\n");
  EXPECT_EQ(s.line(), "6 OK");
  s.send("7 REACH\n");
  EXPECT_THAT(s.line(), StartsWith("7 OK "));
  s.send("8 MOVE L 900\n");
  EXPECT_EQ(s.line(), "8 ERR 5 speed limit");
  s.send("9 MOVE L 100\n");  // the failed MOVE consumed the target
  EXPECT_EQ(s.line(), "9 ERR 1 bad request: no target");
  s.send("10 TARGET 400 0 500 0.707107 0 0.707107 0\n11 MOVE J 200\n12 TARGET 400 0 500 1 0 0 0\n");
  EXPECT_EQ(s.line(), "10 OK");
  EXPECT_EQ(s.line(), "12 ERR 2 busy");  // answered during the motion
  EXPECT_EQ(s.line(), "11 + 400.000 0.000 500.000 0 0 0 0");
  EXPECT_EQ(s.line(), "11 OK 0.707107 0.000000 0.707107 0.000000");
  s.send("13 SPEED 300\n14 SPEED 80\n15 JOINTS\n");
  EXPECT_EQ(s.line(), "13 ERR 5 speed limit");
  EXPECT_EQ(s.line(), "14 OK 80");
  EXPECT_THAT(s.line(), StartsWith("15 OK "));
}
