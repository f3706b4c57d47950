#pragma once
// A test fixture: the simulated cell (mock IRB 120 + mock Gocator on one scene) and handeyed's
// service on one io_context in a background thread, driven over the control socket by the
// blocking client as the CLI does. Set `config` before start().
#include "handeye/rpc/client.h"
#include "handeye/service/service.h"
#include "handeye/sim/cell.h"

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/post.hpp>
#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <filesystem>
#include <functional>
#include <future>
#include <thread>

namespace handeye::testing {

class SimServiceTest : public ::testing::Test {
 protected:
  // Runs f on the loop thread (devices, cell and service live there) and returns its value.
  template <class F>
  auto on_loop(F f) {
    std::promise<decltype(f())> p;
    boost::asio::post(io, [&] {
      try {
        p.set_value(f());
      } catch (...) {
        p.set_exception(std::current_exception());
      }
    });
    return p.get_future().get();
  }

  void SetUp() override {
    using namespace std::chrono_literals;
    spdlog::set_level(spdlog::level::warn);
    dir = std::filesystem::temp_directory_path() /
          ("handeye_" + std::to_string(::getpid()) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    config = load_config_file(std::filesystem::path(HANDEYE_SOURCE_DIR) / "config/sim.json");
    config.daemon.socket_path = (dir / "h.sock").string();
    config.daemon.state_dir = (dir / "state").string();
    config.calibration.settle_ms = 20;
    config.sensor.reconnect = {100, 500};
    config.robot.reconnect = {100, 500};
  }

  void start() {
    using namespace std::chrono_literals;
    on_loop([&] {
      sim::CellOptions options;
      options.speedup = 25.0;
      options.seed = 7;
#if defined(__SANITIZE_ADDRESS__)
      // Rendering runs on the loop and is ~50x slower under ASan (service_run_test.cpp says more).
      options.scene.profile_rate_hz = 25.0;
#endif
      cell = std::make_unique<sim::SimulatedCell>(io.get_executor(), options);
      config.robot.port = cell->robot_port();
      config.sensor.control_port = cell->sensor_control_port();
      config.sensor.data_port = cell->sensor_data_port();
      config.sensor.health_port = cell->sensor_health_port();
      ServiceOptions so;
      so.use_activated_socket = false;
      so.reconnect_wait = 10s;
      service = std::make_unique<Service>(io, config, so);
      service->start();
      return 0;
    });
    rpc::Client c(config.daemon.socket_path);
    ASSERT_TRUE(wait_status(c, [](const nlohmann::json& s) {
      return s["sensor"]["state"] == "ready" && s["robot"]["state"] == "ready";
    })) << "devices did not become ready";
  }

  void TearDown() override {
    on_loop([&] {
      service.reset();
      cell.reset();
      return 0;
    });
    work.reset();
    io.stop();
    thread.join();
    std::filesystem::remove_all(dir);
  }

  // Waits (bounded) until `done(status)` holds; the daemon's status is the event source here.
  static bool wait_status(rpc::Client& c, const std::function<bool(const nlohmann::json&)>& done,
                          std::chrono::seconds limit = std::chrono::seconds(30)) {
    const auto until = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < until) {
      if (done(c.call("status"))) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }

  static std::string held_by(const nlohmann::json& status) {
    const auto& h = status["daemon"]["devices_held_by"];
    return h.is_string() ? h.get<std::string>() : std::string();
  }

  // The reply (a message with an id) to a request sent with send_line, skipping notifications.
  static nlohmann::json reply_of(rpc::Client& c, std::chrono::seconds limit = std::chrono::seconds(60)) {
    const auto until = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < until) {
      auto m = c.next_message(std::chrono::seconds(1));
      if (m && m->contains("id")) return *m;
    }
    ADD_FAILURE() << "no reply";
    return {};
  }

  boost::asio::io_context io;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work{io.get_executor()};
  std::thread thread{[this] { io.run(); }};
  std::filesystem::path dir;
  Config config;
  std::unique_ptr<sim::SimulatedCell> cell;
  std::unique_ptr<Service> service;
};

}  // namespace handeye::testing
