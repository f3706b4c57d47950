#pragma once
// The one error hierarchy of handeye's APIs: every exception a handeye library throws on purpose
// is a handeye::Error with a kind, so a boundary (the control socket, a command-line tool) catches
// one type and translates by kind() instead of a ladder of catches. Lower-level errors
// (boost::system, nlohmann::json) are translated into these where they arise.
#include <stdexcept>
#include <string>

namespace handeye {

enum class ErrorKind {
  network,   // the connection could not be made or was lost
  timeout,   // an operation did not complete within its deadline
  protocol,  // the peer sent bytes that do not follow the protocol
  command,   // the peer understood the request and refused it
  limit,     // refused on this side before anything was sent: workspace, speed
  input,     // a file, a field or an argument a user gave is wrong (the message names it)
  busy,      // the resource is in use by another operation (the message names it)
  remote,    // the other end of handeye's own control socket answered with an error
  storage,   // a file or directory handeye keeps cannot be written: disk full, permissions, read-only
  plan,      // a pose plan cannot be made or used: a pose outside the workspace, a design out of reach
};
const char* to_string(ErrorKind kind);

class Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  ErrorKind kind() const noexcept { return kind_; }

 private:
  ErrorKind kind_;
};

// The connection could not be made or was lost (refused, reset, closed by the peer).
class NetworkError : public Error {
 public:
  explicit NetworkError(const std::string& what) : Error(ErrorKind::network, what) {}

 protected:
  NetworkError(ErrorKind kind, const std::string& what) : Error(kind, what) {}
};

// An operation did not complete within its deadline. The connection is closed afterwards.
class TimeoutError : public NetworkError {
 public:
  explicit TimeoutError(const std::string& what) : NetworkError(ErrorKind::timeout, what) {}
};

// The peer sent bytes that do not follow the protocol (bad framing, bad sizes, bad text).
class ProtocolError : public Error {
 public:
  explicit ProtocolError(const std::string& what) : Error(ErrorKind::protocol, what) {}
};

// The peer understood the request and refused it (a status code or error reply).
class CommandError : public Error {
 public:
  CommandError(int code, const std::string& what) : Error(ErrorKind::command, what), code_(code) {}
  int code() const noexcept { return code_; }

 protected:
  CommandError(ErrorKind kind, int code, const std::string& what) : Error(kind, what), code_(code) {}

 private:
  int code_;
};

// Bad input from a user: the message names the file, field or argument and what is wrong.
class InputError : public Error {
 public:
  explicit InputError(const std::string& what) : Error(ErrorKind::input, what) {}
};

// The resource is in use: the message says by what.
class BusyError : public Error {
 public:
  explicit BusyError(const std::string& what) : Error(ErrorKind::busy, what) {}
};

// What handeye keeps on disk (the run store) cannot be written: the message names the path and why.
class StorageError : public Error {
 public:
  explicit StorageError(const std::string& what) : Error(ErrorKind::storage, what) {}
};

inline const char* to_string(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::network:
      return "network";
    case ErrorKind::timeout:
      return "timeout";
    case ErrorKind::protocol:
      return "protocol";
    case ErrorKind::command:
      return "command";
    case ErrorKind::limit:
      return "limit";
    case ErrorKind::input:
      return "input";
    case ErrorKind::busy:
      return "busy";
    case ErrorKind::remote:
      return "remote";
    case ErrorKind::storage:
      return "storage";
    case ErrorKind::plan:
      return "plan";
  }
  return "unknown";
}

}  // namespace handeye
