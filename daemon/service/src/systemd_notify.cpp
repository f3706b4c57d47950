#include "handeye/service/systemd_notify.h"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <sys/socket.h>

#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace handeye::systemd {

Notifier::Notifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  enabled_ = socket != nullptr && *socket != '\0';
  std::uint64_t usec = 0;
  // > 0 only when WATCHDOG_USEC is set and WATCHDOG_PID (if set) is us.
  if (sd_watchdog_enabled(/*unset_environment=*/0, &usec) > 0 && usec > 0) {
    watchdog_ = std::chrono::microseconds(usec);
  }
}

std::optional<std::chrono::microseconds> Notifier::watchdog_interval() const {
  if (!watchdog_) return std::nullopt;
  return *watchdog_ / 2;
}

void Notifier::send(const std::string& state) {
  if (!enabled_) return;
  const int rc = sd_notify(0, state.c_str());
  if (rc < 0) spdlog::warn("sd_notify({}) failed: {}", state.substr(0, state.find('\n')), std::strerror(-rc));
}

void Notifier::ready(const std::string& status) {
  last_status_ = status;
  send("READY=1\nSTATUS=" + status);
}

void Notifier::status(const std::string& status) {
  if (status == last_status_) return;
  last_status_ = status;
  send("STATUS=" + status);
}

void Notifier::watchdog() {
  send("WATCHDOG=1");
}

void Notifier::reloading() {
  send("RELOADING=1");
}

void Notifier::stopping(const std::string& status) {
  last_status_ = status;
  send("STOPPING=1\nSTATUS=" + status);
}

std::optional<int> activated_socket() {
  const int n = sd_listen_fds(/*unset_environment=*/1);
  if (n < 0) throw std::runtime_error(std::string("sd_listen_fds: ") + std::strerror(-n));
  if (n == 0) return std::nullopt;
  if (n > 1) throw std::runtime_error("systemd passed " + std::to_string(n) + " sockets; handeyed takes one");
  const int fd = SD_LISTEN_FDS_START;
  if (sd_is_socket_unix(fd, SOCK_STREAM, /*listening=*/1, nullptr, 0) <= 0) {
    throw std::runtime_error("the socket systemd passed is not a listening AF_UNIX stream socket");
  }
  return fd;
}

}  // namespace handeye::systemd
