#include "handeye/rpc/client.h"

#include "handeye/rpc/jsonrpc.h"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace handeye::rpc {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

Client::Client(const std::string& socket_path, std::chrono::milliseconds timeout) : timeout_(timeout) {
  sockaddr_un address{};
  if (socket_path.size() >= sizeof(address.sun_path)) throw NoDaemonError(socket_path + ": socket path too long");
  address.sun_family = AF_UNIX;
  std::memcpy(address.sun_path, socket_path.c_str(), socket_path.size() + 1);
  fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw NoDaemonError(std::string("socket: ") + std::strerror(errno));
  // connect() on a Unix socket does not block for long: it succeeds, or fails at once (no
  // listener, backlog full -> EAGAIN is reported as no daemon too).
  if (::connect(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    throw NoDaemonError("cannot connect to handeyed at " + socket_path + ": " + std::strerror(err), err);
  }
}

bool NoDaemonError::permission_denied() const {
  return errno_ == EACCES || errno_ == EPERM;
}

Client::~Client() {
  if (fd_ >= 0) ::close(fd_);
}

void Client::send_line(const std::string& line) {
  std::string data = line + "\n";
  std::size_t sent = 0;
  const auto until = Clock::now() + timeout_;
  while (sent < data.size()) {
    const ssize_t n = ::send(fd_, data.data() + sent, data.size() - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
      throw NetworkError(std::string("handeyed connection lost while sending: ") + std::strerror(errno));
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now());
    if (left.count() <= 0) throw TimeoutError("timed out sending to handeyed");
    pollfd p{fd_, POLLOUT, 0};
    ::poll(&p, 1, static_cast<int>(left.count()));
  }
}

std::optional<std::string> Client::next_line(std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  for (;;) {
    // Only the bytes that came since the last look are searched: a long line arrives in many
    // reads, and scanning it from its start each time costs more than the timeout of a poll.
    if (const auto nl = buffer_.find('\n', scanned_); nl != std::string::npos) {
      std::string line = buffer_.substr(0, nl);
      buffer_.erase(0, nl + 1);
      scanned_ = 0;
      return line;
    }
    scanned_ = buffer_.size();
    // Past the deadline the socket is still asked, without waiting: a zero timeout means "take
    // what is ready", however long the wait for the clock was.
    const auto left = std::max(std::chrono::milliseconds(0),
                               std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()));
    pollfd p{fd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, static_cast<int>(left.count()));
    if (ready < 0 && errno == EINTR) continue;
    if (ready == 0) return std::nullopt;
    char chunk[65536];
    const ssize_t n = ::recv(fd_, chunk, sizeof(chunk), 0);
    if (n == 0) throw NetworkError("handeyed closed the connection");
    if (n < 0) {
      if (errno == EINTR || errno == EAGAIN) continue;
      throw NetworkError(std::string("handeyed connection lost: ") + std::strerror(errno));
    }
    buffer_.append(chunk, static_cast<std::size_t>(n));
  }
}

std::optional<json> Client::next_message(std::chrono::milliseconds timeout) {
  if (!pending_.empty()) {
    json m = std::move(pending_.front());
    pending_.pop_front();
    return m;
  }
  auto line = next_line(timeout);
  if (!line) return std::nullopt;
  json value = json::parse(*line, nullptr, false);
  if (value.is_discarded()) throw ProtocolError("handeyed sent a line that is not JSON: " + line->substr(0, 200));
  return value;
}

json Client::call(const std::string& method, const json& params) {
  const std::int64_t id = next_id_++;
  json request = {{"jsonrpc", "2.0"}, {"method", method}, {"id", id}};
  if (!params.is_null()) request["params"] = params;
  send_line(to_line(request));
  const auto until = Clock::now() + timeout_;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now());
    auto line = left.count() >= 0 ? next_line(left) : std::nullopt;
    if (!line)
      throw TimeoutError("handeyed did not answer " + method + " within " + std::to_string(timeout_.count()) + " ms");
    json reply = json::parse(*line, nullptr, false);
    if (reply.is_discarded()) throw ProtocolError("handeyed sent a line that is not JSON");
    if (!reply.is_object() || !reply.contains("id")) {
      pending_.push_back(std::move(reply));  // a notification
      continue;
    }
    if (reply["id"] != id) {
      // An error about a line the daemon could not attribute (id null) is ours too.
      if (!reply["id"].is_null()) continue;
    }
    if (reply.contains("error")) {
      const auto& e = reply["error"];
      throw CallError(e.value("code", kInternalError), e.value("message", std::string("error")),
                      e.value("data", json()));
    }
    return reply.value("result", json());
  }
}

}  // namespace handeye::rpc
