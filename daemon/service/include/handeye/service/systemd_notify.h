#pragma once
// What handeyed tells systemd (sd_notify: READY=1, STATUS=, WATCHDOG=1, RELOADING=1, STOPPING=1)
// and what systemd hands it (a listening socket under socket activation). Outside systemd
// (no NOTIFY_SOCKET) every call is a cheap no-op.
#include <chrono>
#include <optional>
#include <string>

namespace handeye::systemd {

class Notifier {
 public:
  Notifier();  // reads NOTIFY_SOCKET and WATCHDOG_USEC (with WATCHDOG_PID) once

  bool enabled() const { return enabled_; }
  // The interval systemd expects WATCHDOG=1 within; nullopt when the watchdog is off.
  std::optional<std::chrono::microseconds> watchdog_timeout() const { return watchdog_; }
  // Half of it: how often the event loop should ping.
  std::optional<std::chrono::microseconds> watchdog_interval() const;

  void ready(const std::string& status);
  void status(const std::string& status);
  void watchdog();
  void reloading();
  void stopping(const std::string& status);

  // The last STATUS= sent, for tests and `status`.
  const std::string& last_status() const { return last_status_; }

 private:
  void send(const std::string& state);
  bool enabled_ = false;
  std::optional<std::chrono::microseconds> watchdog_;
  std::string last_status_;
};

// The single AF_UNIX stream socket passed by systemd (LISTEN_FDS), or nullopt when not socket
// activated. Throws std::runtime_error when systemd passed something else.
std::optional<int> activated_socket();

}  // namespace handeye::systemd
