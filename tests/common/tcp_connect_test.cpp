// handeye::tcp_connect on ephemeral loopback ports: nothing here leaves the machine.
#include "handeye/common/tcp_connect.h"

#include "handeye/common/errors.h"
#include "handeye/common/run_blocking.h"

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <vector>

namespace handeye {
namespace {

namespace asio = boost::asio;
using asio::ip::tcp;
using namespace std::chrono_literals;
using ::testing::HasSubstr;

const asio::ip::address kLoopback = asio::ip::make_address("127.0.0.1");

// A port that was free a moment ago: bound, then released.
std::uint16_t free_port(asio::io_context& io) {
  tcp::acceptor a(io, tcp::endpoint(kLoopback, 0));
  return a.local_endpoint().port();
}

TEST(TcpConnect, ConnectsToAListenerAndSetsNoDelay) {
  asio::io_context io;
  tcp::acceptor acceptor(io, tcp::endpoint(kLoopback, 0));
  tcp::socket socket(io);
  run_blocking(io, tcp_connect(socket, "127.0.0.1", acceptor.local_endpoint().port(), 2s, "the test server"));
  ASSERT_TRUE(socket.is_open());
  EXPECT_EQ(socket.remote_endpoint().port(), acceptor.local_endpoint().port());
  EXPECT_FALSE(connected_to_itself(socket));
  tcp::no_delay no_delay;
  socket.get_option(no_delay);
  EXPECT_TRUE(no_delay.value());
}

TEST(TcpConnect, ARefusedPortIsANetworkErrorNamingThePeerAndTheAddress) {
  asio::io_context io;
  const auto port = free_port(io);
  tcp::socket socket(io);
  try {
    run_blocking(io, tcp_connect(socket, "127.0.0.1", port, 2s, "the test server"));
    FAIL() << "connected to a port nobody listens on";
  } catch (const TimeoutError& e) {
    FAIL() << "a refused connection is not a timeout: " << e.what();
  } catch (const NetworkError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cannot connect to the test server at 127.0.0.1:" + std::to_string(port)));
    EXPECT_EQ(e.kind(), ErrorKind::network);
  }
}

// A listener whose accept queue is full drops new SYNs (Linux does not refuse them): the connect
// hangs in SYN retransmission until the deadline closes the socket.
TEST(TcpConnect, ADeadlineExpiresAgainstAListenerThatNeverAccepts) {
  asio::io_context io;
  tcp::acceptor acceptor(io, tcp::endpoint(kLoopback, 0).protocol());
  acceptor.bind(tcp::endpoint(kLoopback, 0));
  acceptor.listen(0);  // room for one connection that is never accepted
  const auto target = acceptor.local_endpoint();
  std::vector<std::unique_ptr<tcp::socket>> fillers;
  for (int i = 0; i < 4; ++i) {
    fillers.push_back(std::make_unique<tcp::socket>(io));
    fillers.back()->async_connect(target, [](const boost::system::error_code&) {});
  }
  io.run_for(200ms);
  io.restart();

  tcp::socket socket(io);
  const auto start = std::chrono::steady_clock::now();
  try {
    run_blocking(io, tcp_connect(socket, "127.0.0.1", target.port(), 300ms, "the test server"));
    FAIL() << "connected to a listener with a full backlog";
  } catch (const TimeoutError& e) {
    EXPECT_THAT(e.what(), HasSubstr("connecting to the test server at 127.0.0.1:" + std::to_string(target.port()) +
                                    " timed out after 300 ms"));
  }
  const auto took = std::chrono::steady_clock::now() - start;
  EXPECT_GE(took, 300ms);
  // Without the deadline the connect would retransmit its SYN for about two minutes; the margin
  // is for the sanitizer builds on a loaded machine.
  EXPECT_LT(took, 3s);
  EXPECT_FALSE(socket.is_open());
}

// The guard's test: a socket bound to a loopback port and connected to that same port completes a
// TCP simultaneous open with itself, which is what a connect to a free ephemeral port can do by
// chance (too rarely to provoke through tcp_connect itself).
TEST(TcpConnect, ASocketConnectedToItselfIsRecognised) {
  asio::io_context io;
  tcp::socket socket(io, tcp::endpoint(kLoopback, 0));
  const auto self = socket.local_endpoint();
  boost::system::error_code ec;
  socket.connect(self, ec);
  ASSERT_FALSE(ec) << ec.message();
  EXPECT_TRUE(connected_to_itself(socket));

  tcp::socket unconnected(io);
  EXPECT_FALSE(connected_to_itself(unconnected));
}

}  // namespace
}  // namespace handeye
