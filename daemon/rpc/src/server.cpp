#include "handeye/rpc/server.h"

#include "handeye/common/bounded_queue.h"
#include "handeye/common/deadline.h"
#include "handeye/io/logging.h"

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/asio/write.hpp>
#include <spdlog/spdlog.h>

#include <sys/socket.h>
#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <system_error>

namespace handeye::rpc {

namespace asio = boost::asio;
using local = asio::local::stream_protocol;
using nlohmann::json;

struct Server::Session {
  Session(local::socket s, std::size_t capacity)
      : socket(std::move(s)), outgoing(capacity), wake(socket.get_executor()) {}
  local::socket socket;
  BoundedQueue<std::string> outgoing;
  asio::steady_timer wake;  // the writer sleeps on it while the queue is empty
  Caller caller;
  std::set<std::string> topics;
  bool closing = false;       // no more reads; the writer flushes and closes
  bool reader_done = false;
  bool writer_done = false;
};

namespace {

Caller peer_of(local::socket& socket, std::uint64_t id) {
  Caller caller;
  caller.client_id = id;
  ucred cred{};
  socklen_t len = sizeof(cred);
  if (::getsockopt(socket.native_handle(), SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0) {
    caller.pid = cred.pid;
    caller.uid = static_cast<int>(cred.uid);
    caller.gid = static_cast<int>(cred.gid);
  }
  return caller;
}

}  // namespace

Server::Server(asio::io_context& io, const Dispatcher& dispatcher, ServerOptions options)
    : io_(io), dispatcher_(dispatcher), options_(options), acceptor_(io) {}

Server::~Server() {
  stop();
  *alive_ = false;
}

void Server::bind(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto status = fs::symlink_status(path, ec);
  if (!ec && fs::exists(status)) {
    if (!fs::is_socket(status)) throw std::runtime_error(path + ": exists and is not a socket; refusing to replace it");
    local::socket probe(io_);
    boost::system::error_code connect_ec;
    probe.connect(local::endpoint(path), connect_ec);
    if (!connect_ec) throw std::runtime_error(path + ": another server is listening on this socket");
    fs::remove(path, ec);  // stale, left by a daemon that died
  }
  const auto parent = fs::path(path).parent_path();
  if (!parent.empty()) fs::create_directories(parent, ec);
  acceptor_.open(local());
  try {
    acceptor_.bind(local::endpoint(path));
  } catch (const boost::system::system_error& e) {
    acceptor_.close();
    throw std::runtime_error(path + ": cannot bind the control socket: " + e.code().message());
  }
  own_file_ = true;
  path_ = path;
  // Owner and group (the operators' group) may connect, nobody else.
  if (::chmod(path.c_str(), 0660) != 0) {
    throw std::runtime_error(path + ": cannot set mode 0660: " + std::system_category().message(errno));
  }
  acceptor_.listen(asio::socket_base::max_listen_connections);
}

void Server::adopt(int listening_fd) {
  acceptor_.assign(local(), listening_fd);
  own_file_ = false;
  path_ = acceptor_.local_endpoint().path();
}

void Server::start() {
  asio::co_spawn(io_, accept_loop(), logging::log_escaped_exception("the control socket's accept loop"));
}

void Server::stop() {
  if (stopped_) return;
  stopped_ = true;
  boost::system::error_code ec;
  acceptor_.close(ec);
  std::error_code remove_ec;
  if (own_file_ && !path_.empty()) std::filesystem::remove(path_, remove_ec);
  for (auto& [id, session] : sessions_) close(*session);
  sessions_.clear();
}

asio::awaitable<void> Server::accept_loop() {
  const auto alive = alive_;
  while (!stopped_) {
    boost::system::error_code ec;
    local::socket socket = co_await acceptor_.async_accept(asio::redirect_error(asio::use_awaitable, ec));
    if (!*alive) co_return;
    if (ec) {
      if (stopped_ || ec == asio::error::operation_aborted) co_return;
      // Out of descriptors and the like: log, breathe, go on accepting.
      spdlog::warn("control socket: accept failed: {}", ec.message());
      asio::steady_timer pause(io_, std::chrono::milliseconds(100));
      co_await pause.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      if (!*alive) co_return;
      continue;
    }
    if (static_cast<int>(sessions_.size()) >= options_.max_clients) {
      ++stats_.refused;
      asio::co_spawn(io_, refuse(std::move(socket)),
                     logging::log_escaped_exception("a refusal to a client over the limit"));
      continue;
    }
    ++stats_.accepted;
    const auto id = next_client_id_++;
    auto session = std::make_shared<Session>(std::move(socket), options_.queue_capacity);
    session->caller = peer_of(session->socket, id);
    spdlog::debug("control socket: {} connected", session->caller.describe());
    sessions_.emplace(id, session);
    asio::co_spawn(io_, read_loop(session), logging::log_escaped_exception("a client's reader"));
    asio::co_spawn(io_, write_loop(session), logging::log_escaped_exception("a client's writer"));
  }
}

asio::awaitable<void> Server::refuse(local::socket socket) {
  spdlog::warn("control socket: refusing a client, already {} connected (daemon.max_clients)", sessions_.size());
  const auto line =
      to_line(make_error(nullptr, server_error(ServerError::too_many_clients,
                                               "too many clients (" + std::to_string(options_.max_clients) + ")")
                                      .error())) +
      "\n";
  Deadline deadline(socket.get_executor(), std::chrono::seconds(1), [&socket] {
    boost::system::error_code ignored;
    socket.close(ignored);
  });
  boost::system::error_code ec;
  co_await asio::async_write(socket, asio::buffer(line), asio::redirect_error(asio::use_awaitable, ec));
  socket.close(ec);
}

void Server::push(Session& session, std::string line) {
  if (session.closing) return;
  if (!session.outgoing.push(std::move(line))) ++stats_.dropped_lines;
  session.wake.cancel();
}

void Server::close(Session& session) {
  session.closing = true;
  boost::system::error_code ec;
  session.socket.shutdown(local::socket::shutdown_both, ec);
  session.socket.close(ec);
  session.wake.cancel();
}

asio::awaitable<void> Server::read_loop(std::shared_ptr<Session> session) {
  const auto alive = alive_;
  std::string buffer;
  const std::size_t limit = options_.max_line_bytes;
  while (!session->closing) {
    boost::system::error_code ec;
    // The dynamic buffer's maximum makes read_until stop with not_found on an oversized line.
    const std::size_t n = co_await asio::async_read_until(session->socket, asio::dynamic_buffer(buffer, limit + 1),
                                                          '\n', asio::redirect_error(asio::use_awaitable, ec));
    if (!*alive) co_return;
    if (ec == asio::error::not_found) {
      spdlog::warn("control socket: {} sent a line longer than {} bytes; closing it", session->caller.describe(), limit);
      push(*session, to_line(make_error(nullptr, Error{kInvalidRequest,
                                                        "request line longer than " + std::to_string(limit) +
                                                            " bytes; closing the connection",
                                                        {{"kind", "line_too_long"}, {"limit", limit}}})) +
                         "\n");
      session->closing = true;  // the writer flushes the error, then closes
      session->wake.cancel();
      break;
    }
    std::string line;
    if (ec) {
      // A last line without its newline (a client that half-closed) still counts.
      if (ec != asio::error::eof || buffer.empty() || session->closing) break;
      line = std::move(buffer);
      buffer.clear();
    } else {
      line = buffer.substr(0, n - 1);
      buffer.erase(0, n);
    }
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) {
      if (ec) break;
      continue;  // blank lines (a person pressing enter in socat) are ignored
    }
    ++stats_.requests;
    auto reply = co_await dispatcher_.handle_line(line, session->caller);
    if (!*alive) co_return;
    if (reply) push(*session, std::move(*reply) + "\n");
    if (ec) break;
  }
  session->reader_done = true;
  if (!session->closing) {
    // The peer stopped sending; let the writer flush what is queued, then close.
    session->closing = true;
    session->wake.cancel();
  }
  if (session->writer_done) sessions_.erase(session->caller.client_id);
}

asio::awaitable<void> Server::write_loop(std::shared_ptr<Session> session) {
  const auto alive = alive_;
  std::string chunk;
  for (;;) {
    chunk.clear();
    // Several queued lines go out in one write.
    while (chunk.size() < 65536) {
      auto line = session->outgoing.pop();
      if (!line) break;
      chunk += *line;
    }
    if (chunk.empty()) {
      if (session->closing) break;
      session->wake.expires_at(asio::steady_timer::time_point::max());
      boost::system::error_code ec;
      co_await session->wake.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      if (!*alive) co_return;
      continue;
    }
    Deadline deadline(session->socket.get_executor(), options_.write_timeout, [s = session.get()] {
      boost::system::error_code ignored;
      s->socket.close(ignored);
    });
    boost::system::error_code ec;
    co_await asio::async_write(session->socket, asio::buffer(chunk), asio::redirect_error(asio::use_awaitable, ec));
    if (!*alive) co_return;
    if (deadline.expired()) {
      ++stats_.write_timeouts;
      spdlog::warn("control socket: {} did not read for {} ms; closed", session->caller.describe(),
                   options_.write_timeout.count());
    }
    if (ec) break;
  }
  session->writer_done = true;
  close(*session);
  spdlog::debug("control socket: {} disconnected", session->caller.describe());
  if (session->reader_done) {
    sessions_.erase(session->caller.client_id);
  }
}

void Server::notify(const std::string& method, const json& params) {
  std::string line;
  for (auto& [id, session] : sessions_) {
    if (!session->topics.contains(method)) continue;
    if (line.empty()) line = to_line(make_notification(method, params)) + "\n";
    push(*session, line);
  }
}

std::vector<std::string> Server::subscribe(std::uint64_t client_id, const std::vector<std::string>& topics) {
  for (std::size_t i = 0; i < topics.size(); ++i) {
    if (std::find(kTopics.begin(), kTopics.end(), topics[i]) == kTopics.end()) {
      throw invalid_params("params.topics[" + std::to_string(i) + "]",
                           "unknown topic \"" + topics[i] + "\" (run.progress, run.finished, device.state)");
    }
  }
  auto it = sessions_.find(client_id);
  if (it == sessions_.end()) return {};
  const auto& chosen = topics.empty() ? kTopics : topics;
  it->second->topics = std::set<std::string>(chosen.begin(), chosen.end());
  return std::vector<std::string>(it->second->topics.begin(), it->second->topics.end());
}

void Server::unsubscribe(std::uint64_t client_id) {
  if (auto it = sessions_.find(client_id); it != sessions_.end()) it->second->topics.clear();
}

ServerStats Server::stats() const {
  ServerStats s = stats_;
  s.clients = sessions_.size();
  return s;
}

}  // namespace handeye::rpc
