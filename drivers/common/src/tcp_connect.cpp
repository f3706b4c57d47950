#include "handeye/common/tcp_connect.h"

#include "handeye/common/deadline.h"
#include "handeye/common/errors.h"

#include <boost/asio/connect.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/use_awaitable.hpp>

#include <fmt/format.h>

namespace handeye {

namespace asio = boost::asio;
using asio::ip::tcp;

bool connected_to_itself(const tcp::socket& socket) {
  boost::system::error_code local_ec, remote_ec;
  const auto local = socket.local_endpoint(local_ec);
  const auto remote = socket.remote_endpoint(remote_ec);
  return !local_ec && !remote_ec && local == remote;
}

boost::asio::awaitable<void> tcp_connect(tcp::socket& socket, const std::string& host, std::uint16_t port,
                                         std::chrono::steady_clock::duration timeout, const std::string& peer) {
  const std::string where = fmt::format("{} at {}:{}", peer, host, port);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(timeout).count();
  const auto executor = co_await asio::this_coro::executor;
  tcp::resolver resolver(executor);
  // One deadline for both steps: a slow resolver leaves the connect only what remains.
  Deadline deadline(executor, timeout, [&resolver, &socket] {
    resolver.cancel();
    boost::system::error_code ignored;
    socket.close(ignored);
  });
  boost::system::error_code ec;
  const auto endpoints =
      co_await resolver.async_resolve(host, std::to_string(port), asio::redirect_error(asio::use_awaitable, ec));
  if (deadline.expired()) throw TimeoutError(fmt::format("resolving the host of {} timed out after {} ms", where, ms));
  if (ec) throw NetworkError(fmt::format("cannot resolve the host of {}: {}", where, ec.message()));
  co_await asio::async_connect(socket, endpoints, asio::redirect_error(asio::use_awaitable, ec));
  deadline.disarm();
  if (deadline.expired()) throw TimeoutError(fmt::format("connecting to {} timed out after {} ms", where, ms));
  if (ec) throw NetworkError(fmt::format("cannot connect to {}: {}", where, ec.message()));
  if (connected_to_itself(socket)) {
    socket.close(ec);
    throw NetworkError(
        fmt::format("cannot connect to {}: nothing listens there (the socket connected to itself)", where));
  }
  socket.set_option(tcp::no_delay(true), ec);
}

}  // namespace handeye
