#pragma once
// The control socket: JSON-RPC 2.0 over a Unix stream socket, one compact JSON object per line.
// Each client has a reader (requests handled one after another, in order) and a writer draining
// a bounded outgoing queue; notifications are pushed onto every subscriber's queue without ever
// waiting, so a slow or stuck client delays nobody: its queue drops the oldest lines (counted)
// and a client that takes no part of a write for write_timeout (64 KiB at a time) is closed.
// A client that sends nothing for idle_timeout, is not subscribed and has no request in flight
// is closed, so idle connections cannot hold every slot. A client over max_clients still has its
// first request read: a method of served_when_full (the ones that stop things, and status) is
// served, anything else gets the -32008 error reply; then the connection is closed.
#include "handeye/rpc/dispatch.h"

#include <boost/asio/io_context.hpp>
#include <boost/asio/local/stream_protocol.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

namespace handeye::rpc {

struct ServerOptions {
  std::size_t max_line_bytes = 1 << 20;  // longer lines: -32600 and the connection is closed
  std::size_t queue_capacity = 256;      // outgoing lines per client
  int max_clients = 64;
  std::chrono::milliseconds write_timeout{10000};
  // Closes a client that sent nothing for this long (not while subscribed or while its request
  // runs); zero: never.
  std::chrono::milliseconds idle_timeout{0};
  // Methods still served, one request per connection, to a client over max_clients.
  std::set<std::string> served_when_full;
  // How long a client over the limit has to send its first request, and how many such clients
  // are read at once (beyond that they get the -32008 reply without being read).
  std::chrono::milliseconds over_limit_read_timeout{2000};
  int max_over_limit_clients = 16;
};

struct ServerStats {
  std::size_t clients = 0;
  std::uint64_t accepted = 0;
  std::uint64_t refused = 0;            // over max_clients, sent -32008 (or closed_unanswered)
  std::uint64_t closed_unanswered = 0;  // over max_clients in a flood: 64 refusals in flight, closed at once
  std::uint64_t served_over_limit = 0;  // over max_clients, request of served_when_full served
  std::uint64_t idle_closed = 0;        // closed after idle_timeout
  std::uint64_t requests = 0;           // lines handled
  std::uint64_t dropped_lines = 0;      // outgoing lines dropped by full client queues
  std::uint64_t write_timeouts = 0;     // clients closed because they did not read
};

// Topics a client may subscribe to.
inline const std::vector<std::string> kTopics = {"run.progress", "run.finished", "device.state"};

class Server {
 public:
  Server(boost::asio::io_context& io, const Dispatcher& dispatcher, const ServerOptions& options = {});
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds `path` and listens: a stale socket file is replaced, one a live server answers on is
  // an error (BusyError), as is a path that exists and is not a socket (InputError); a bind that
  // fails is a NetworkError. The file gets mode 0660 (StorageError when it cannot).
  void bind(const std::string& path);
  // Listens on a socket passed by systemd (socket activation); the file is systemd's.
  void adopt(int listening_fd);
  std::string path() const;

  void start();  // accepts clients until stop()
  void stop();   // closes the listener and every client; removes the socket file it created

  // Queues `method` with `params` for every client subscribed to it; never waits.
  void notify(const std::string& method, const nlohmann::json& params);
  // Replaces a client's subscriptions (empty: all topics). Throws RpcException for an unknown topic.
  std::vector<std::string> subscribe(std::uint64_t client_id, const std::vector<std::string>& topics);
  void unsubscribe(std::uint64_t client_id);

  ServerStats stats() const;
  void set_options(const ServerOptions& options);

 private:
  // The server's state, shared with its coroutines (each holds it): a coroutine that resumes
  // after the Server is gone finds it stopped, not freed.
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace handeye::rpc
