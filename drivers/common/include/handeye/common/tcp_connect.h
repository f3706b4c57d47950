#pragma once
// The one way a handeye client opens a TCP connection to a device: resolve the host, connect to
// the first address that accepts, both within one deadline. Used by the robot and sensor drivers
// and by the robot's commissioning check, so that all three report failures alike.
#include <boost/asio/awaitable.hpp>
#include <boost/asio/ip/tcp.hpp>

#include <chrono>
#include <cstdint>
#include <string>

namespace handeye {

// Connects `socket` (closed or never opened) to host:port, resolving and connecting within
// `timeout`; `peer` names the device in the errors ("the robot", "the sensor's control channel").
// Throws TimeoutError when the deadline passes first (the socket is then closed), NetworkError when
// the host does not resolve, the connection is refused, or the socket connected to itself: on
// loopback a connect to a free ephemeral port can pick that very port as its source and complete
// a TCP simultaneous open with nobody listening, which counts as refused. TCP_NODELAY is set: every
// handeye protocol sends small requests and waits for their replies.
// `socket` must outlive the coroutine.
boost::asio::awaitable<void> tcp_connect(boost::asio::ip::tcp::socket& socket, const std::string& host,
                                         std::uint16_t port, std::chrono::steady_clock::duration timeout,
                                         const std::string& peer);

// True when the connected socket's two ends are the same address and port (the self-connect).
bool connected_to_itself(const boost::asio::ip::tcp::socket& socket);

}  // namespace handeye
