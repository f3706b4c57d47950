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

struct Session {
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

struct Server::Impl {
  Impl(asio::io_context& context, const Dispatcher& table, ServerOptions opts)
      : io(context), dispatcher(table), options(opts), acceptor(context) {}

  void bind(const std::string& file);
  void adopt(int listening_fd);
  static void start(const std::shared_ptr<Impl>& self);
  void stop();
  void push(Session& session, std::string line);
  void close(Session& session);
  void notify(const std::string& method, const json& params);
  std::vector<std::string> subscribe(std::uint64_t client_id, const std::vector<std::string>& topics);
  void unsubscribe(std::uint64_t client_id);
  ServerStats current_stats() const;

  static asio::awaitable<void> accept_loop(std::shared_ptr<Impl> self);
  static asio::awaitable<void> read_loop(std::shared_ptr<Impl> self, std::shared_ptr<Session> session);
  static asio::awaitable<void> write_loop(std::shared_ptr<Impl> self, std::shared_ptr<Session> session);
  static asio::awaitable<void> refuse(std::shared_ptr<Impl> self, local::socket socket);

  asio::io_context& io;
  // Owned by the service, which stops the server before it goes: no coroutine touches it after
  // `stopped` is set.
  const Dispatcher& dispatcher;
  ServerOptions options;
  local::acceptor acceptor;
  std::string path;
  bool own_file = false;
  bool stopped = false;
  std::uint64_t next_client_id = 1;
  std::map<std::uint64_t, std::shared_ptr<Session>> sessions;
  ServerStats stats;
};


void Server::Impl::bind(const std::string& file) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto status = fs::symlink_status(file, ec);
  if (!ec && fs::exists(status)) {
    if (!fs::is_socket(status)) throw std::runtime_error(file + ": exists and is not a socket; refusing to replace it");
    local::socket probe(io);
    boost::system::error_code connect_ec;
    probe.connect(local::endpoint(file), connect_ec);
    if (!connect_ec) throw std::runtime_error(file + ": another server is listening on this socket");
    fs::remove(file, ec);  // stale, left by a daemon that died
  }
  const auto parent = fs::path(file).parent_path();
  if (!parent.empty()) fs::create_directories(parent, ec);
  acceptor.open(local());
  try {
    acceptor.bind(local::endpoint(file));
  } catch (const boost::system::system_error& e) {
    acceptor.close();
    throw std::runtime_error(file + ": cannot bind the control socket: " + e.code().message());
  }
  own_file = true;
  path = file;
  // Owner and group (the operators' group) may connect, nobody else.
  if (::chmod(file.c_str(), 0660) != 0) {
    throw std::runtime_error(file + ": cannot set mode 0660: " + std::system_category().message(errno));
  }
  acceptor.listen(asio::socket_base::max_listen_connections);
}

void Server::Impl::adopt(int listening_fd) {
  acceptor.assign(local(), listening_fd);
  own_file = false;
  path = acceptor.local_endpoint().path();
}

void Server::Impl::start(const std::shared_ptr<Impl>& self) {
  asio::co_spawn(self->io, accept_loop(self), logging::log_escaped_exception("the control socket's accept loop"));
}

void Server::Impl::stop() {
  if (stopped) return;
  stopped = true;
  boost::system::error_code ec;
  acceptor.close(ec);
  std::error_code remove_ec;
  if (own_file && !path.empty()) std::filesystem::remove(path, remove_ec);
  for (auto& [id, session] : sessions) close(*session);
  sessions.clear();
}

asio::awaitable<void> Server::Impl::accept_loop(std::shared_ptr<Impl> self) {
  while (!self->stopped) {
    boost::system::error_code ec;
    local::socket socket = co_await self->acceptor.async_accept(asio::redirect_error(asio::use_awaitable, ec));
    if (self->stopped) co_return;
    if (ec) {
      if (self->stopped || ec == asio::error::operation_aborted) co_return;
      // Out of descriptors and the like: log, breathe, go on accepting.
      spdlog::warn("control socket: accept failed: {}", ec.message());
      asio::steady_timer pause(self->io, std::chrono::milliseconds(100));
      co_await pause.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      if (self->stopped) co_return;
      continue;
    }
    if (static_cast<int>(self->sessions.size()) >= self->options.max_clients) {
      ++self->stats.refused;
      asio::co_spawn(self->io, refuse(self, std::move(socket)),
                     logging::log_escaped_exception("a refusal to a client over the limit"));
      continue;
    }
    ++self->stats.accepted;
    const auto id = self->next_client_id++;
    auto session = std::make_shared<Session>(std::move(socket), self->options.queue_capacity);
    session->caller = peer_of(session->socket, id);
    spdlog::debug("control socket: {} connected", session->caller.describe());
    self->sessions.emplace(id, session);
    asio::co_spawn(self->io, read_loop(self, session), logging::log_escaped_exception("a client's reader"));
    asio::co_spawn(self->io, write_loop(self, session), logging::log_escaped_exception("a client's writer"));
  }
}

asio::awaitable<void> Server::Impl::refuse(std::shared_ptr<Impl> self, local::socket socket) {
  spdlog::warn("control socket: refusing a client, already {} connected (daemon.max_clients)", self->sessions.size());
  const auto line =
      to_line(make_error(nullptr, server_error(ServerError::too_many_clients,
                                               "too many clients (" + std::to_string(self->options.max_clients) + ")")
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

void Server::Impl::push(Session& session, std::string line) {
  if (session.closing) return;
  if (!session.outgoing.push(std::move(line))) ++stats.dropped_lines;
  session.wake.cancel();
}

void Server::Impl::close(Session& session) {
  session.closing = true;
  boost::system::error_code ec;
  session.socket.shutdown(local::socket::shutdown_both, ec);
  session.socket.close(ec);
  session.wake.cancel();
}

asio::awaitable<void> Server::Impl::read_loop(std::shared_ptr<Impl> self, std::shared_ptr<Session> session) {
  std::string buffer;
  const std::size_t limit = self->options.max_line_bytes;
  while (!session->closing) {
    boost::system::error_code ec;
    // The dynamic buffer's maximum makes read_until stop with not_found on an oversized line.
    const std::size_t n = co_await asio::async_read_until(session->socket, asio::dynamic_buffer(buffer, limit + 1),
                                                          '\n', asio::redirect_error(asio::use_awaitable, ec));
    if (self->stopped) co_return;
    if (ec == asio::error::not_found) {
      spdlog::warn("control socket: {} sent a line longer than {} bytes; closing it", session->caller.describe(), limit);
      self->push(*session, to_line(make_error(nullptr, Error{kInvalidRequest,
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
    ++self->stats.requests;
    auto reply = co_await self->dispatcher.handle_line(line, session->caller);
    if (self->stopped) co_return;
    if (reply) self->push(*session, std::move(*reply) + "\n");
    if (ec) break;
  }
  session->reader_done = true;
  if (!session->closing) {
    // The peer self->stopped sending; let the writer flush what is queued, then close.
    session->closing = true;
    session->wake.cancel();
  }
  if (session->writer_done) self->sessions.erase(session->caller.client_id);
}

asio::awaitable<void> Server::Impl::write_loop(std::shared_ptr<Impl> self, std::shared_ptr<Session> session) {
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
      if (self->stopped) co_return;
      continue;
    }
    Deadline deadline(session->socket.get_executor(), self->options.write_timeout, [s = session.get()] {
      boost::system::error_code ignored;
      s->socket.close(ignored);
    });
    boost::system::error_code ec;
    co_await asio::async_write(session->socket, asio::buffer(chunk), asio::redirect_error(asio::use_awaitable, ec));
    if (self->stopped) co_return;
    if (deadline.expired()) {
      ++self->stats.write_timeouts;
      spdlog::warn("control socket: {} did not read for {} ms; closed", session->caller.describe(),
                   self->options.write_timeout.count());
    }
    if (ec) break;
  }
  session->writer_done = true;
  self->close(*session);
  spdlog::debug("control socket: {} disconnected", session->caller.describe());
  if (session->reader_done) {
    self->sessions.erase(session->caller.client_id);
  }
}

void Server::Impl::notify(const std::string& method, const json& params) {
  std::string line;
  for (auto& [id, session] : sessions) {
    if (!session->topics.contains(method)) continue;
    if (line.empty()) line = to_line(make_notification(method, params)) + "\n";
    push(*session, line);
  }
}

std::vector<std::string> Server::Impl::subscribe(std::uint64_t client_id, const std::vector<std::string>& topics) {
  for (std::size_t i = 0; i < topics.size(); ++i) {
    if (std::find(kTopics.begin(), kTopics.end(), topics[i]) == kTopics.end()) {
      throw invalid_params("params.topics[" + std::to_string(i) + "]",
                           "unknown topic \"" + topics[i] + "\" (run.progress, run.finished, device.state)");
    }
  }
  auto it = sessions.find(client_id);
  if (it == sessions.end()) return {};
  const auto& chosen = topics.empty() ? kTopics : topics;
  it->second->topics = std::set<std::string>(chosen.begin(), chosen.end());
  return std::vector<std::string>(it->second->topics.begin(), it->second->topics.end());
}

void Server::Impl::unsubscribe(std::uint64_t client_id) {
  if (auto it = sessions.find(client_id); it != sessions.end()) it->second->topics.clear();
}

ServerStats Server::Impl::current_stats() const {
  ServerStats s = stats;
  s.clients = sessions.size();
  return s;
}

Server::Server(asio::io_context& io, const Dispatcher& dispatcher, ServerOptions options)
    : impl_(std::make_shared<Impl>(io, dispatcher, options)) {}
Server::~Server() { impl_->stop(); }
void Server::bind(const std::string& path) { impl_->bind(path); }
void Server::adopt(int listening_fd) { impl_->adopt(listening_fd); }
std::string Server::path() const { return impl_->path; }
void Server::start() { Impl::start(impl_); }
void Server::stop() { impl_->stop(); }
void Server::notify(const std::string& method, const json& params) { impl_->notify(method, params); }
std::vector<std::string> Server::subscribe(std::uint64_t client_id, const std::vector<std::string>& topics) {
  return impl_->subscribe(client_id, topics);
}
void Server::unsubscribe(std::uint64_t client_id) { impl_->unsubscribe(client_id); }
ServerStats Server::stats() const { return impl_->current_stats(); }
void Server::set_options(const ServerOptions& options) { impl_->options = options; }

}  // namespace handeye::rpc
