// sensor.check and robot.check over handeyed's control socket, on the simulated cell: the report of
// the configured devices, the daemon's own connections given back afterwards, and the refusals.
#include "handeye/rpc/client.h"
#include "handeye/service/service.h"
#include "handeye/sim/cell.h"

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <gtest/gtest.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <filesystem>
#include <future>
#include <memory>
#include <thread>

namespace handeye {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

class CheckRpc : public ::testing::Test {
 protected:
  template <class F>
  auto on_loop(F f) {
    std::promise<decltype(f())> p;
    boost::asio::post(io, [&] { p.set_value(f()); });
    return p.get_future().get();
  }
  void SetUp() override {
    spdlog::set_level(spdlog::level::warn);
    dir = fs::temp_directory_path() / ("handeye_check_rpc_" + std::to_string(::getpid()) + "_" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
    config = load_config_file(fs::path(HANDEYE_SOURCE_DIR) / "config/sim.json");
    config.daemon.socket_path = (dir / "h.sock").string();
    config.daemon.state_dir = (dir / "state").string();
    config.sensor.reconnect = {100, 500};
    config.robot.reconnect = {100, 500};
    thread = std::thread([this] { io.run(); });
    on_loop([&] {
      cell = std::make_unique<sim::SimulatedCell>(io.get_executor(), sim::CellOptions{});
      config.robot.port = cell->robot_port();
      config.sensor.control_port = cell->sensor_control_port();
      config.sensor.data_port = cell->sensor_data_port();
      config.sensor.health_port = cell->sensor_health_port();
      ServiceOptions so;
      so.use_activated_socket = false;
      service = std::make_unique<Service>(io, config, so);
      service->start();
      return 0;
    });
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
    fs::remove_all(dir);
  }
  // The device's state in status, after waiting for it to become ready (status is polled: the
  // blocking client has no other view of the daemon's devices).
  bool ready_again(rpc::Client& c, const char* device) {
    for (int i = 0; i < 100; ++i) {
      if (c.call("status")[device]["state"] == "ready") return true;
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }

  boost::asio::io_context io;
  boost::asio::executor_work_guard<boost::asio::io_context::executor_type> work{io.get_executor()};
  std::thread thread;
  fs::path dir;
  Config config;
  std::unique_ptr<sim::SimulatedCell> cell;
  std::unique_ptr<Service> service;
};

TEST_F(CheckRpc, RobotCheckReportsTheConfiguredRobotAndGivesItBack) {
  rpc::Client c(config.daemon.socket_path);
  ASSERT_TRUE(ready_again(c, "robot"));
  const auto r = c.call("robot.check", json::object());
  EXPECT_TRUE(r["passed"].get<bool>()) << r.dump(2);
  EXPECT_EQ(r["lines"][4]["name"], "reach of the plan");
  EXPECT_EQ(r["lines"][4]["verdict"], "pass") << r.dump(2);
  EXPECT_TRUE(ready_again(c, "robot")) << "the daemon reconnects after the check";
}

TEST_F(CheckRpc, SensorCheckReportsTheConfiguredSensor) {
  rpc::Client c(config.daemon.socket_path);
  ASSERT_TRUE(ready_again(c, "sensor"));
  const auto r = c.call("sensor.check", {{"profiles", 20}});
  EXPECT_TRUE(r["passed"].get<bool>()) << r.dump(2);
  EXPECT_EQ(r["lines"].size(), 9u);
  EXPECT_TRUE(ready_again(c, "sensor"));
}

TEST_F(CheckRpc, MovesNeedManualMotionAndParamsAreChecked) {
  rpc::Client c(config.daemon.socket_path);
  try {
    c.call("robot.check", {{"move", true}});
    ADD_FAILURE() << "robot.check with move ran with allow_manual_motion false";
  } catch (const rpc::CallError& e) {
    EXPECT_EQ(e.code(), -32002) << e.what();
  }
  try {
    c.call("sensor.check", {{"profiles", 1}});
    ADD_FAILURE() << "profiles 1 accepted";
  } catch (const rpc::CallError& e) {
    EXPECT_EQ(e.code(), -32602) << e.what();
    EXPECT_NE(std::string(e.what()).find("params.profiles"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace handeye
