// `handeye sensor check` and `handeye robot check` as processes against the simulated cell (every
// line passes, exit 0) and against a faulty mock (the line of the fault fails, exit 1).
#include "handeye/sim/cell.h"

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <future>
#include <memory>
#include <string>
#include <thread>

namespace asio = boost::asio;
using namespace std::chrono_literals;

namespace {

struct Result {
  int exit_code = -1;
  std::string out;
};

Result run_cli(const std::string& args) {
  const std::string command = std::string(HANDEYE_CLI) + " " + args + " 2>&1";
  Result r;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) r.out.append(buf, n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// The cell runs on its own thread while the CLI process talks to it.
class CheckCli : public ::testing::Test {
 protected:
  template <class F>
  auto on_cell(F f) {
    std::packaged_task<decltype(f())()> task(std::move(f));
    auto result = task.get_future();
    asio::post(io, [&task] { task(); });
    return result.get();
  }
  void SetUp() override {
    handeye::sim::CellOptions options;
    options.robot_heartbeat = 300ms;
#if defined(__SANITIZE_ADDRESS__)
    options.scene.profile_rate_hz = 25.0;  // rendering is ~50x slower under ASan: 200 Hz cannot be kept
#endif
    cell = std::make_unique<handeye::sim::SimulatedCell>(io.get_executor(), options);
    thread = std::thread([this] { io.run(); });
  }
  void TearDown() override {
    on_cell([this] {
      cell.reset();
      return 0;
    });
    work.reset();
    thread.join();
  }
  std::string robot_args() const {
    return "robot check --host 127.0.0.1 --port " + std::to_string(cell->robot_port()) +
           " --move --move-mm 3 --move-speed 20 --heartbeat-ms 300";
  }

  asio::io_context io;
  asio::executor_work_guard<asio::io_context::executor_type> work{io.get_executor()};
  std::unique_ptr<handeye::sim::SimulatedCell> cell;
  std::thread thread;
};

}  // namespace

TEST_F(CheckCli, SensorCheckPassesOnTheSimulatedCell) {
  const auto r = run_cli("sensor check --host 127.0.0.1 --control-port " + std::to_string(cell->sensor_control_port()) +
                         " --data-port " + std::to_string(cell->sensor_data_port()) + " --health-port " +
                         std::to_string(cell->sensor_health_port()) + " --profiles 20");
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("PASS    clock"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("all checks passed"), std::string::npos) << r.out;
}

TEST_F(CheckCli, RobotCheckWithMovesPassesOnTheSimulatedCell) {
  const auto r = run_cli(robot_args() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["passed"].get<bool>());
  EXPECT_EQ(j["lines"].size(), 9u) << r.out;
}

TEST_F(CheckCli, RobotCheckExitsOneAndNamesTheFault) {
  on_cell([this] {
    cell->robot().set_faults({.stop_ignored = true});
    return 0;
  });
  const auto r = run_cli(robot_args());
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("FAIL    STOP during a move"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("1 check(s) failed"), std::string::npos) << r.out;
}
