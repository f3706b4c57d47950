#pragma once
// handeyed itself: the configuration, the devices (one DeviceOwner), the run store, the control
// socket with its methods (control_api.h), at most one run at a time, and what systemd is told.
// Everything runs on one io_context; only the solver's arithmetic and the run store's writes run
// on a worker thread so the loop stays responsive.
//
// Service is a handle on a shared core: every coroutine and callback of the daemon holds the core
// (a shared_ptr, or a weak_ptr while it sleeps), never a raw pointer to the Service, so work that
// is still suspended when the Service goes away finds a closed core, not freed memory.
#include "handeye/io/config.h"
#include "handeye/rpc/server.h"

#include <boost/asio/io_context.hpp>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace handeye {

namespace devices {
class DeviceOwner;
}

struct ServiceOptions {
  std::filesystem::path config_file;  // re-read on reload(); empty: reload refused
  bool use_activated_socket = true;   // take the socket systemd passes, when it passes one
  // How long a pose waits for a lost device (tests shorten it).
  std::chrono::milliseconds reconnect_wait{30000};
};

struct ServiceCore;

class Service {
 public:
  Service(boost::asio::io_context& io, Config config, ServiceOptions options = {});
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Binds the control socket (or adopts systemd's), starts the devices, marks runs a crash left
  // "running" as interrupted, tells systemd READY=1 and starts the watchdog. Throws on failure.
  void start();
  // SIGTERM: STOPPING=1, a running run is cancelled (robot stopped), then the socket closes and
  // `on_stopped` runs (the main loop ends). Returns at once.
  void request_stop(const std::string& reason);
  // SIGHUP: re-reads the config file; a bad one is refused (logged) and the old one kept.
  // Returns the error when refused.
  std::optional<std::string> reload();
  void on_stopped(std::function<void()> callback);

  const Config& config() const;
  const rpc::Server& server() const;
  std::string socket_path() const;
  bool running_run() const;
  devices::DeviceOwner& devices();

 private:
  std::shared_ptr<ServiceCore> core_;
};

// The version of handeye ("0.1.0"), from the CMake project.
const char* version();

}  // namespace handeye
