#pragma once
// handeyed itself: the configuration, the devices (one DeviceOwner), the run store, the control
// socket with its methods (control_api.h), at most one run at a time, and what systemd is told.
// Everything runs on one io_context; only the solver's arithmetic and the run store's writes run
// on a worker thread so the loop stays responsive.
//
// Service is a handle on a shared core: every coroutine and callback of the daemon holds the core
// (a shared_ptr, or a weak_ptr while it sleeps), never a raw pointer to the Service, so work that
// is still suspended when the Service goes away finds a closed core, not freed memory.
#include "handeye/io/atomic_file.h"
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
  // How long a device call (calibration.start, calibration.verify, sensor.capture, robot.move,
  // robot.pose) waits for a device that is still connecting (just after start-up or socket
  // activation) before it is refused; shorter than the 10 s a `handeye` command waits for a reply.
  std::chrono::milliseconds device_connect_wait{5000};
  // Every file write of the run store (tests inject failures); empty: write_file_atomically.
  FileWriter state_writer;
};

struct ServiceCore;

class Service {
 public:
  Service(boost::asio::io_context& io, Config config, ServiceOptions options = {});
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // The constructor takes the state dir's lock (run_store.h): BusyError when another handeyed
  // holds it, before anything is read or written.
  // start() removes what a killed daemon left (temporary files), marks runs whose end was not
  // recorded as interrupted, binds the control socket (or adopts systemd's), starts the devices,
  // tells systemd READY=1 and starts the watchdog. Throws on failure. A state dir that cannot be
  // written is no failure: the daemon runs read-only (status says so) and refuses runs.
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
