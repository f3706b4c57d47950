// `handeye profile` end to end: the real binary against the mock sensor, which runs on its own
// thread and io_context in this test process (loopback, ephemeral ports).

#include "handeye/mock/mock_gocator.h"
#include "support/command_runner.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>

#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <future>
#include <sstream>
#include <string>
#include <thread>

namespace go = handeye::gocator;
namespace mock = handeye::mock;
using namespace std::chrono_literals;

namespace {

struct SensorReport {
  bool running = false;
  std::uint64_t triggers = 0;
  std::uint64_t starts = 0;
  std::uint64_t stops = 0;
};

class SensorThread {
 public:
  explicit SensorThread(mock::MockGocatorConfig config, std::function<void(mock::MockGocator&)> setup = {},
                        bool close_at_once = false) {
    std::promise<std::array<std::uint16_t, 3>> ports;
    auto ready = ports.get_future();
    // What the thread uses after set_value() is captured by value: the constructor has returned then.
    thread_ = std::thread([this, &ports, config, setup, close_at_once] {
      mock::MockGocator sensor(io_.get_executor(), config);
      if (setup) setup(sensor);
      const std::array<std::uint16_t, 3> bound{sensor.control_port(), sensor.data_port(), sensor.health_port()};
      if (close_at_once) sensor.close();  // before the ports are handed out: nobody listens then
      ports.set_value(bound);
      auto work = boost::asio::make_work_guard(io_);
      io_.run();
      report_.running = sensor.running();
      report_.triggers = sensor.commands(go::CommandId::trigger);
      report_.starts = sensor.commands(go::CommandId::start);
      report_.stops = sensor.commands(go::CommandId::stop);
    });
    ports_ = ready.get();
  }
  ~SensorThread() { finish(); }
  SensorReport finish() {
    if (thread_.joinable()) {
      io_.stop();
      thread_.join();
    }
    return report_;
  }
  std::string port_options() const {
    return " --control-port " + std::to_string(ports_[0]) + " --data-port " + std::to_string(ports_[1]) +
           " --health-port " + std::to_string(ports_[2]);
  }

 private:
  boost::asio::io_context io_;
  std::thread thread_;
  std::array<std::uint16_t, 3> ports_{};
  SensorReport report_;
};

handeye::testing::CommandResult run_cli(const std::string& arguments) {
  return handeye::testing::run_command(std::string(HANDEYE_CLI) + " profile --host 127.0.0.1" + arguments);
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

std::size_t flat_valid_points() {
  const auto p = mock::flat_scene(0.0)(0, 0);
  std::size_t n = 0;
  for (double z : p.z_mm) n += std::isfinite(z) ? 1 : 0;
  return n;
}

mock::MockGocatorConfig streaming() {
  mock::MockGocatorConfig c;
  c.rate_hz = 200;
  return c;
}

}  // namespace

TEST(GocatorProfileCli, PrintsJsonLinesAndStopsTheSensorItStarted) {
  SensorThread sensor(streaming());
  const auto r = run_cli(sensor.port_options() + " --count 3 --format jsonl");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto out = lines(r.out);
  ASSERT_EQ(out.size(), 3u) << r.out.substr(0, 300);
  std::uint64_t previous = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto j = nlohmann::json::parse(out[i]);
    ASSERT_TRUE(j.contains("frame") && j.contains("timestamp_us") && j.contains("source") && j.contains("points_mm"));
    const auto frame = j["frame"].get<std::uint64_t>();
    if (i > 0) {
      EXPECT_EQ(frame, previous + 1);
    }
    previous = frame;
    EXPECT_EQ(j["source"].get<int>(), 0);
    ASSERT_EQ(j["points_mm"].size(), flat_valid_points());
    EXPECT_EQ(j["points_mm"][0].size(), 2u);
    EXPECT_NEAR(j["points_mm"][0][1].get<double>(), 0.0, 1e-3);
  }
  EXPECT_NE(r.err.find("Gocator 2340 serial 40123"), std::string::npos) << r.err;
  const auto report = sensor.finish();
  EXPECT_EQ(report.starts, 1u);
  EXPECT_EQ(report.stops, 1u);
  EXPECT_FALSE(report.running);
}

TEST(GocatorProfileCli, CsvHasOneRowPerPoint) {
  SensorThread sensor(streaming());
  const auto r = run_cli(sensor.port_options() + " --count 2 --format csv");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto out = lines(r.out);
  ASSERT_EQ(out.size(), 1 + 2 * flat_valid_points());
  EXPECT_EQ(out[0], "frame,timestamp_us,source,x_mm,z_mm");
  EXPECT_EQ(std::count(out[1].begin(), out[1].end(), ','), 4);
}

TEST(GocatorProfileCli, LeavesARunningSensorRunning) {
  auto c = streaming();
  c.start_running = true;
  SensorThread sensor(c);
  const auto r = run_cli(sensor.port_options() + " --count 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(lines(r.out).size(), 2u);
  const auto report = sensor.finish();
  EXPECT_EQ(report.starts, 0u);
  EXPECT_EQ(report.stops, 0u);
  EXPECT_TRUE(report.running);
}

TEST(GocatorProfileCli, SoftwareTriggerSendsOneTriggerPerProfile) {
  mock::MockGocatorConfig c;
  c.software_trigger = true;
  SensorThread sensor(c);
  const auto r = run_cli(sensor.port_options() + " --count 3 --trigger software");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(lines(r.out).size(), 3u);
  EXPECT_EQ(sensor.finish().triggers, 3u);
}

TEST(GocatorProfileCli, NoSensorIsExitOneWithAClearMessage) {
  SensorThread sensor({}, {}, true);  // bound, then closed: nobody listens on those ports
  const auto r = run_cli(sensor.port_options() + " --count 1 --timeout-ms 1000");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot connect"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

TEST(GocatorProfileCli, RefusedStartIsExitOne) {
  SensorThread sensor(streaming(), [](mock::MockGocator& s) {
    s.faults().refuse[static_cast<std::uint16_t>(go::CommandId::start)] = -1000;
  });
  const auto r = run_cli(sensor.port_options() + " --count 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("refused 'start': invalid state (-1000)"), std::string::npos) << r.err;
}

TEST(GocatorProfileCli, SilentSensorIsExitOneAfterTheTimeout) {
  SensorThread sensor(streaming(), [](mock::MockGocator& s) { s.faults().stall = true; });
  const auto r = run_cli(sensor.port_options() + " --count 1 --timeout-ms 300");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no reply within 300 ms"), std::string::npos) << r.err;
}

TEST(GocatorProfileCli, GarbageRepliesAreExitOne) {
  SensorThread sensor(streaming(), [](mock::MockGocator& s) { s.faults().wrong_reply_id = true; });
  const auto r = run_cli(sensor.port_options() + " --count 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("expected the reply to 'get protocol version'"), std::string::npos) << r.err;
}
