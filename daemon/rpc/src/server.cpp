#include "handeye/rpc/server.h"

#include "handeye/common/bounded_queue.h"
#include "handeye/common/deadline.h"
#include "handeye/common/errors.h"
#include "handeye/io/logging.h"

#include <spdlog/spdlog.h>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/asio/write.hpp>

#include <sys/socket.h>
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <system_error>

namespace handeye::rpc {

namespace asio = boost::asio;
using local = asio::local::stream_protocol;
using nlohmann::json;

struct Session {
  Session(local::socket s, std::size_t capacity)
      : socket(std::move(s)), outgoing(capacity), wake(socket.get_executor()), idle(socket.get_executor()) {}
  local::socket socket;
  BoundedQueue<std::string> outgoing;
  asio::steady_timer wake;  // the writer sleeps on it while the queue is empty
  asio::steady_timer idle;  // the idle watch sleeps on it until the client would be idle
  Caller caller;
  std::set<std::string> topics;
  std::chrono::steady_clock::time_point last_request = std::chrono::steady_clock::now();
  bool handling = false;  // a request of this client is being handled
  bool closing = false;   // no more reads; the writer flushes and closes
  bool reader_done = false;
  bool writer_done = false;
};

namespace {

// What one write hands the socket at most (queued lines are gathered up to it, a longer line is
// sent in slices of it); write_timeout is the longest a client may take to read this much.
constexpr std::size_t kWriteSliceBytes = 65536;

// Clients over the limit that have their -32008 and are drained (up to a second each) at once;
// beyond that a connection is closed unanswered.
constexpr int kMaxRefusing = 64;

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
      : io(context), dispatcher(table), options(std::move(opts)), acceptor(context) {}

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
  static asio::awaitable<void> idle_watch(std::shared_ptr<Impl> self, std::shared_ptr<Session> session);
  static asio::awaitable<void> refuse(std::shared_ptr<Impl> self, local::socket socket);
  static asio::awaitable<void> reply_and_drain(local::socket& socket, const std::string& reply);
  static asio::awaitable<void> serve_over_limit(std::shared_ptr<Impl> self, local::socket socket);
  std::string too_many_clients_line(const json& id) const;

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
  int over_limit_reading = 0;  // clients over the limit whose first request is being read
  int refusing = 0;            // clients over the limit sent -32008 unread, not closed yet
  ServerStats stats;
};

void Server::Impl::bind(const std::string& file) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto status = fs::symlink_status(file, ec);
  if (!ec && fs::exists(status)) {
    if (!fs::is_socket(status)) throw InputError(file + ": exists and is not a socket; refusing to replace it");
    local::socket probe(io);
    boost::system::error_code connect_ec;
    probe.connect(local::endpoint(file), connect_ec);
    if (!connect_ec) throw BusyError(file + ": another server is listening on this socket");
    fs::remove(file, ec);  // stale, left by a daemon that died
  }
  const auto parent = fs::path(file).parent_path();
  if (!parent.empty()) fs::create_directories(parent, ec);
  acceptor.open(local());
  try {
    acceptor.bind(local::endpoint(file));
  } catch (const boost::system::system_error& e) {
    acceptor.close();
    throw NetworkError(file + ": cannot bind the control socket: " + e.code().message());
  }
  own_file = true;
  path = file;
  // Owner and group (the operators' group) may connect, nobody else.
  if (::chmod(file.c_str(), 0660) != 0) {
    throw StorageError(file + ": cannot set mode 0660: " + std::system_category().message(errno));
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
      if (self->over_limit_reading < self->options.max_over_limit_clients && !self->options.served_when_full.empty()) {
        asio::co_spawn(self->io, serve_over_limit(self, std::move(socket)),
                       logging::log_escaped_exception("a client over the limit"));
      } else if (self->refusing < kMaxRefusing) {
        ++self->stats.refused;
        asio::co_spawn(self->io, refuse(self, std::move(socket)),
                       logging::log_escaped_exception("a refusal to a client over the limit"));
      } else {
        // A flood: descriptors are what the other clients need, so these are closed at once.
        ++self->stats.refused;
        ++self->stats.closed_unanswered;
        boost::system::error_code ignored;
        socket.close(ignored);
      }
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
    asio::co_spawn(self->io, idle_watch(self, session), logging::log_escaped_exception("a client's idle watch"));
  }
}

std::string Server::Impl::too_many_clients_line(const json& id) const {
  return to_line(make_error(id, server_error(ServerError::too_many_clients,
                                             "too many clients (" + std::to_string(options.max_clients) +
                                                 ", daemon.max_clients); this connection is closed")
                                    .error())) +
         "\n";
}

asio::awaitable<void> Server::Impl::refuse(std::shared_ptr<Impl> self, local::socket socket) {
  spdlog::warn("control socket: refusing a client, already {} connected (daemon.max_clients)", self->sessions.size());
  ++self->refusing;
  co_await reply_and_drain(socket, self->too_many_clients_line(nullptr));
  --self->refusing;
}

// The reply, then the sending side shut and what the client still sends read (into a small
// buffer, reused) until it closes, for at most a second. Closing at once would leave the client's
// request unread, which resets the connection: its send fails and it never reads the reply.
asio::awaitable<void> Server::Impl::reply_and_drain(local::socket& socket, const std::string& reply) {
  Deadline deadline(socket.get_executor(), std::chrono::seconds(1), [&socket] {
    boost::system::error_code ignored;
    socket.close(ignored);
  });
  boost::system::error_code ec;
  if (!reply.empty())
    co_await asio::async_write(socket, asio::buffer(reply), asio::redirect_error(asio::use_awaitable, ec));
  socket.shutdown(local::socket::shutdown_send, ec);
  std::array<char, 4096> sink{};
  while (!ec && socket.is_open()) {
    co_await socket.async_read_some(asio::buffer(sink), asio::redirect_error(asio::use_awaitable, ec));
  }
  socket.close(ec);
}

// A client over the limit: its first request is read (bounded in time and size). A single request
// for a method of served_when_full is served, so that a full server can still be told to stop;
// anything else gets -32008 with the request's id (reply_and_drain).
asio::awaitable<void> Server::Impl::serve_over_limit(std::shared_ptr<Impl> self, local::socket socket) {
  ++self->over_limit_reading;
  const auto caller = peer_of(socket, self->next_client_id++);
  boost::system::error_code ec;
  std::string buffer;
  std::size_t n = 0;
  {
    Deadline read_deadline(socket.get_executor(), self->options.over_limit_read_timeout, [&socket] {
      boost::system::error_code ignored;
      socket.close(ignored);
    });
    const std::size_t limit = self->options.max_line_bytes;
    n = co_await asio::async_read_until(socket, asio::dynamic_buffer(buffer, limit + 1), '\n',
                                        asio::redirect_error(asio::use_awaitable, ec));
  }
  --self->over_limit_reading;
  if (self->stopped) co_return;
  std::string line;
  if (!ec)
    line = buffer.substr(0, n - 1);
  else if (ec == asio::error::eof)
    line = buffer;
  if (!line.empty() && line.back() == '\r') line.pop_back();
  std::string reply;
  json id = nullptr;
  const ParsedLine parsed = parse_line(line);
  const Request* request = nullptr;
  if (!parsed.batch && parsed.entries.size() == 1) request = std::get_if<Request>(&parsed.entries.front());
  if (request) id = request->id;
  if (request && self->options.served_when_full.contains(request->method)) {
    ++self->stats.served_over_limit;
    ++self->stats.requests;
    spdlog::info("control socket: {} over the limit of {} clients: serving its {}", caller.describe(),
                 self->options.max_clients, request->method);
    auto served = co_await self->dispatcher.handle_line(line, caller);
    if (self->stopped) co_return;
    if (served) reply = std::move(*served) + "\n";
  } else {
    ++self->stats.refused;
    spdlog::warn("control socket: refusing {}{}, already {} connected (daemon.max_clients)", caller.describe(),
                 request ? " (" + request->method + ")" : std::string(), self->sessions.size());
    if (!(request && request->notification)) reply = self->too_many_clients_line(id);
  }
  co_await reply_and_drain(socket, reply);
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
  session.idle.cancel();
}

asio::awaitable<void> Server::Impl::idle_watch(std::shared_ptr<Impl> self, std::shared_ptr<Session> session) {
  while (!session->closing && !self->stopped) {
    const auto timeout = self->options.idle_timeout;
    if (timeout.count() <= 0) co_return;
    const auto now = std::chrono::steady_clock::now();
    // A subscriber waits for notifications and a caller for its reply: neither is idle.
    if (!session->topics.empty() || session->handling) session->last_request = now;
    const auto due = session->last_request + timeout;
    if (now >= due) {
      ++self->stats.idle_closed;
      spdlog::info("control socket: {} sent nothing for {} ms (daemon.idle_timeout_ms); closed",
                   session->caller.describe(), timeout.count());
      self->close(*session);
      co_return;
    }
    session->idle.expires_at(due);
    boost::system::error_code ec;
    co_await session->idle.async_wait(asio::redirect_error(asio::use_awaitable, ec));
  }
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
    session->last_request = std::chrono::steady_clock::now();
    if (ec == asio::error::not_found) {
      spdlog::warn("control socket: {} sent a line longer than {} bytes; closing it", session->caller.describe(),
                   limit);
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
    session->handling = true;
    auto reply = co_await self->dispatcher.handle_line(line, session->caller);
    session->handling = false;
    session->last_request = std::chrono::steady_clock::now();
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
    while (chunk.size() < kWriteSliceBytes) {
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
    // The deadline is for progress, not for the whole chunk: each slice has write_timeout to go, so
    // a client that reads a long reply (a capture with points is megabytes) steadily, slower than
    // the loop writes it, is served, and one that stops reading is closed.
    boost::system::error_code ec;
    for (std::size_t sent = 0; sent < chunk.size() && !ec;) {
      const std::size_t slice = std::min(kWriteSliceBytes, chunk.size() - sent);
      Deadline deadline(session->socket.get_executor(), self->options.write_timeout, [s = session.get()] {
        boost::system::error_code ignored;
        s->socket.close(ignored);
      });
      co_await asio::async_write(session->socket, asio::buffer(chunk.data() + sent, slice),
                                 asio::redirect_error(asio::use_awaitable, ec));
      if (self->stopped) co_return;
      if (deadline.expired()) {
        ++self->stats.write_timeouts;
        spdlog::warn("control socket: {} did not read for {} ms; closed", session->caller.describe(),
                     self->options.write_timeout.count());
      }
      sent += slice;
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

Server::Server(asio::io_context& io, const Dispatcher& dispatcher, const ServerOptions& options)
    : impl_(std::make_shared<Impl>(io, dispatcher, options)) {}
Server::~Server() {
  // A destructor must not throw (it is noexcept, and may run while an exception unwinds): closing
  // the listener and the clients on the way out is best effort.
  try {
    impl_->stop();
  } catch (...) {
  }
}
void Server::bind(const std::string& path) {
  impl_->bind(path);
}
void Server::adopt(int listening_fd) {
  impl_->adopt(listening_fd);
}
std::string Server::path() const {
  return impl_->path;
}
void Server::start() {
  Impl::start(impl_);
}
void Server::stop() {
  impl_->stop();
}
void Server::notify(const std::string& method, const json& params) {
  impl_->notify(method, params);
}
std::vector<std::string> Server::subscribe(std::uint64_t client_id, const std::vector<std::string>& topics) {
  return impl_->subscribe(client_id, topics);
}
void Server::unsubscribe(std::uint64_t client_id) {
  impl_->unsubscribe(client_id);
}
ServerStats Server::stats() const {
  return impl_->current_stats();
}
void Server::set_options(const ServerOptions& options) {
  impl_->options = options;
}

}  // namespace handeye::rpc
