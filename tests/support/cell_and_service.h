#pragma once
// The simulated cell (mock IRB 120 + mock Gocator on one scene) and handeyed's service on one
// io_context in a background thread, for the benches that drive the daemon over its control
// socket as the CLI does (the tests have SimServiceTest in tests/daemon/sim_service_fixture.h).
// The service's socket and state dir are made under `dir`.
#include "handeye/io/config.h"
#include "handeye/rpc/client.h"
#include "handeye/service/service.h"
#include "handeye/sim/cell.h"
#include "support/run_on_loop.h"

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

namespace handeye::testing {

class CellAndService {
 public:
  CellAndService(Config config, const sensor_model::Scene& scene, std::uint64_t seed, double speedup,
                 const std::filesystem::path& dir)
      : config_(std::move(config)) {
    std::filesystem::create_directories(dir / "state");
    config_.daemon.socket_path = (dir / "h.sock").string();
    config_.daemon.state_dir = (dir / "state").string();
    testing::run_on_loop(io_, [&] {
      sim::CellOptions options;
      options.scene = scene;
      options.seed = seed;
      options.speedup = speedup;
      cell_ = std::make_unique<sim::SimulatedCell>(io_.get_executor(), options);
      config_.robot.port = cell_->robot_port();
      config_.sensor.control_port = cell_->sensor_control_port();
      config_.sensor.data_port = cell_->sensor_data_port();
      config_.sensor.health_port = cell_->sensor_health_port();
      ServiceOptions so;
      so.use_activated_socket = false;
      service_ = std::make_unique<Service>(io_, config_, so);
      service_->start();
    });
  }
  ~CellAndService() {
    testing::run_on_loop(io_, [&] {
      service_.reset();
      cell_.reset();
    });
    work_.reset();
    io_.stop();
    thread_.join();
  }

  const std::string& socket() const { return config_.daemon.socket_path; }

  void wait_ready() const {
    rpc::Client c(socket());
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < until) {
      const nlohmann::json s = c.call("status");
      if (s["sensor"]["state"] == "ready" && s["robot"]["state"] == "ready") return;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    throw std::runtime_error("the simulated devices did not become ready");
  }

 private:
  Config config_;
  boost::asio::io_context io_;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work_{io_.get_executor()};
  std::thread thread_{[this] { io_.run(); }};
  std::unique_ptr<sim::SimulatedCell> cell_;
  std::unique_ptr<Service> service_;
};

}  // namespace handeye::testing
