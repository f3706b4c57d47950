// The run record never lies, and the first use after start-up waits for the devices: handeyed on
// the simulated cell with a state dir that fills up, cannot be written, is read-only, is shared
// by a second daemon or holds what a killed daemon left; and a robot that is still connecting
// when the first calibration.start arrives. A real tmpfs is used where the test may mount one
// (root); the injected writer of the run store covers the same paths anywhere.

#include "handeye/common/errors.h"
#include "handeye/io/atomic_file.h"
#include "handeye/io/logging.h"
#include "handeye/run/run_store.h"
#include "sim_service_fixture.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spdlog/spdlog.h>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/asio/write.hpp>

#include <sys/mount.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <sstream>
#include <system_error>
#include <thread>

namespace handeye {
namespace {

namespace asio = boost::asio;
using asio::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

json read_json(const fs::path& file) {
  return json::parse(read_text(file));
}

// A run.json an earlier daemon left "running".
void write_running_run(const fs::path& state_dir, const std::string& id) {
  fs::create_directories(state_dir / "runs" / id);
  RunRecord r;
  r.id = id;
  r.started_utc = "2026-12-12T13:52:16Z";
  r.planned_poses = 10;
  r.recorded_poses = 3;
  std::ofstream(state_dir / "runs" / id / "run.json") << to_json(r).dump(2) << "\n";
}

// Fills the file system of `dir` until a write fails with ENOSPC.
void fill_disk(const fs::path& dir) {
  std::ofstream out(dir / "filler", std::ios::binary);
  const std::string block(4096, 'x');
  while (out.write(block.data(), static_cast<std::streamsize>(block.size())) && out.flush()) {
  }
}

// Holds the robot's TCP connection unanswered, so the robot stays "connecting" (a controller that
// is slow to answer after a socket activation started the daemon), until forward() joins it to
// the cell's controller.
class HeldLink : public std::enable_shared_from_this<HeldLink> {
 public:
  explicit HeldLink(asio::io_context& io)
      : io_(io), acceptor_(io, tcp::endpoint(asio::ip::address_v4::loopback(), 0)) {}
  std::uint16_t port() const { return acceptor_.local_endpoint().port(); }

  void forward(std::uint16_t target) {
    auto self = shared_from_this();
    // Every connection, not only the first: on a loaded machine the driver may have given up on a
    // held connection and dialled again, and the first one in the listen queue is then dead.
    auto join = [self, target]() -> asio::awaitable<void> {
      while (true) {
        auto client = std::make_shared<tcp::socket>(co_await self->acceptor_.async_accept(asio::use_awaitable));
        auto server = std::make_shared<tcp::socket>(self->io_);
        co_await server->async_connect(tcp::endpoint(asio::ip::address_v4::loopback(), target), asio::use_awaitable);
        asio::co_spawn(self->io_, pump(client, server), logging::log_escaped_exception("the held link"));
        asio::co_spawn(self->io_, pump(server, client), logging::log_escaped_exception("the held link"));
      }
    };
    asio::co_spawn(io_, join, logging::log_escaped_exception("the held link"));
  }

 private:
  static asio::awaitable<void> pump(std::shared_ptr<tcp::socket> from, std::shared_ptr<tcp::socket> to) {
    char buffer[4096];
    try {
      while (true) {
        const auto n = co_await from->async_read_some(asio::buffer(buffer), asio::use_awaitable);
        co_await asio::async_write(*to, asio::buffer(buffer, n), asio::use_awaitable);
      }
    } catch (const std::exception&) {
      boost::system::error_code ignored;
      from->close(ignored);
      to->close(ignored);
    }
  }

  asio::io_context& io_;
  tcp::acceptor acceptor_;
};

class RunRecordTest : public testing::SimServiceTest {
 protected:
  void SetUp() override {
    SimServiceTest::SetUp();
    spdlog::set_level(spdlog::level::off);
    state = config.daemon.state_dir;
  }
  void TearDown() override {
    on_loop([&] {
      service.reset();
      cell.reset();
      return 0;
    });
    if (mounted) ::umount2(state.c_str(), MNT_DETACH);
    SimServiceTest::TearDown();
  }
  // A small tmpfs as the state dir; false (the test skips) where mounting is not allowed.
  bool mount_state_tmpfs(const std::string& options) {
    if (::mount("tmpfs", state.c_str(), "tmpfs", 0, options.c_str()) != 0) return false;
    mounted = true;
    return true;
  }
  fs::path run_json(const std::string& id) const { return run_dir(id) / "run.json"; }

  fs::path state;
  bool mounted = false;
};

// No room for a new run's record: the start is refused naming why, and nothing is left behind.
TEST_F(RunRecordTest, AStartWithNoRoomForTheRunsRecordIsRefusedAndLeavesNothing) {
  if (!mount_state_tmpfs("size=1m")) GTEST_SKIP() << "mounting a tmpfs needs CAP_SYS_ADMIN: " << std::strerror(errno);
  start_cell();
  start_service();
  wait_devices_ready();
  fill_disk(state);
  rpc::Client c(config.daemon.socket_path);
  try {
    c.call("calibration.start");
    ADD_FAILURE() << "a run started on a full state dir";
  } catch (const rpc::CallError& e) {
    EXPECT_EQ(e.code(), -32007) << e.what();
    EXPECT_THAT(e.what(), HasSubstr("calibration.start refused"));
    EXPECT_THAT(e.what(), HasSubstr("no room for a run"));
  }
  std::size_t run_dirs = 0;
  for (const auto& entry : fs::directory_iterator(state / "runs")) run_dirs += entry.is_directory() ? 1 : 0;
  EXPECT_EQ(run_dirs, 0u);
}

// The state dir fills up mid-run: the run fails in the API, and run.json says so too.
TEST_F(RunRecordTest, FullDiskRunEndsOnDiskInTheStateTheApiReported) {
  if (!mount_state_tmpfs("size=2m")) GTEST_SKIP() << "mounting a tmpfs needs CAP_SYS_ADMIN: " << std::strerror(errno);
  start_cell();
  start_service();
  wait_devices_ready();
  rpc::Client c(config.daemon.socket_path, 30s);
  c.call("subscribe", {{"topics", {"run.progress", "run.finished"}}});
  const std::string id = c.call("calibration.start")["run"];
  bool filled = false;
  const auto finished = wait_finished(c, [&](const json& p) {
    if (!filled && p["stage"] == "pose done") {
      fill_disk(state);
      filled = true;
    }
  });
  ASSERT_TRUE(filled);
  EXPECT_EQ(finished["state"], "failed");
  EXPECT_THAT(finished["reason"].get<std::string>(), HasSubstr("No space left on device"));
  const auto on_disk = read_json(run_json(id));
  EXPECT_EQ(on_disk["state"], "failed");
  EXPECT_EQ(on_disk["reason"], finished["reason"]);
  EXPECT_FALSE(fs::exists(state / "runs" / id / ".end-reserve"));
}

// Every write fails once the run has recorded a pose: the API says run.json could not be written,
// and the next start relabels the run without inventing a cause.
TEST_F(RunRecordTest, UnwritableEndIsReportedAndNotBlamedOnACrashAtTheNextStart) {
  auto failing = std::make_shared<std::atomic<bool>>(false);
  auto so = service_options();
  so.state_writer = [failing](const fs::path& file, std::string_view content) {
    if (*failing) throw std::system_error(EIO, std::generic_category(), file.string() + ": write");
    write_file_atomically(file, content);
  };
  start_cell();
  start_service(so);
  wait_devices_ready();
  std::string id;
  {
    rpc::Client c(config.daemon.socket_path, 30s);
    c.call("subscribe", {{"topics", {"run.progress", "run.finished"}}});
    id = c.call("calibration.start")["run"].get<std::string>();
    const auto finished = wait_finished(c, [&](const json& p) {
      if (p["stage"] == "pose done") *failing = true;
    });
    EXPECT_EQ(finished["state"], "failed");
    EXPECT_THAT(finished["warnings"].dump(), HasSubstr("run.json could not be written"));
    const auto result = c.call("calibration.result", {{"run", id}});
    EXPECT_THAT(result["run"]["warnings"].dump(), HasSubstr("still says \\\"running\\\""));
  }
  EXPECT_EQ(read_json(run_json(id))["state"], "running");
  on_loop([&] {
    service.reset();
    return 0;
  });
  start_service();
  const auto relabelled = read_json(run_json(id));
  EXPECT_EQ(relabelled["state"], "interrupted");
  EXPECT_EQ(relabelled["reason"], kUnrecordedEndReason);
  EXPECT_THAT(relabelled["reason"].get<std::string>(), HasSubstr("could not write run.json"));
}

// The service's handle goes only after the write in flight on the solver thread: that write's
// completion is posted to the io_context, which the handle's owner may destroy right after.
TEST_F(RunRecordTest, TheServiceGoesOnlyAfterTheWriteInFlightOffTheLoop) {
  const auto loop_thread = thread.get_id();
  auto armed = std::make_shared<std::atomic<bool>>(false);
  auto writing = std::make_shared<std::promise<void>>();
  auto written = std::make_shared<std::atomic<bool>>(false);
  auto so = service_options();
  so.state_writer = [=](const fs::path& file, std::string_view content) {
    if (std::this_thread::get_id() != loop_thread && armed->exchange(false)) {
      writing->set_value();
      std::this_thread::sleep_for(300ms);  // a slow disk
      write_file_atomically(file, content);
      *written = true;
      return;
    }
    write_file_atomically(file, content);
  };
  start_cell();
  start_service(so);
  wait_devices_ready();
  *armed = true;
  rpc::Client c(config.daemon.socket_path, 30s);
  c.call("calibration.start");
  ASSERT_EQ(writing->get_future().wait_for(30s), std::future_status::ready) << "no write off the loop";
  on_loop([&] {
    service.reset();
    return 0;
  });
  EXPECT_TRUE(*written);
}

// A state dir whose writes fail with EROFS: the daemon starts read-only, says so, refuses runs and
// leaves the run an earlier daemon left running as it is.
TEST_F(RunRecordTest, ReadOnlyStateDirStartsReadOnlyAndRefusesRuns) {
  write_running_run(state, "20261212T135216Z");
  const std::string before = read_text(run_json("20261212T135216Z"));
  auto so = service_options();
  so.state_writer = [](const fs::path& file, std::string_view) {
    throw std::system_error(EROFS, std::generic_category(), file.string() + ": cannot create a temporary file");
  };
  start_cell();
  start_service(so);
  rpc::Client c(config.daemon.socket_path);
  const auto status = c.call("status");
  EXPECT_EQ(status["daemon"]["state_dir_writable"], false);
  EXPECT_THAT(status["daemon"]["state_dir_problem"].get<std::string>(), HasSubstr("Read-only file system"));
  EXPECT_THAT(status["daemon"]["systemd"]["status"].get<std::string>(), HasSubstr("read-only state dir"));
  try {
    c.call("calibration.start");
    ADD_FAILURE() << "calibration.start was accepted";
  } catch (const rpc::CallError& e) {
    EXPECT_EQ(e.code(), -32007);
    EXPECT_THAT(e.what(), HasSubstr("calibration.start refused: the state dir cannot be written"));
  }
  EXPECT_EQ(c.call("runs.list")["runs"][0]["id"], "20261212T135216Z");
  EXPECT_EQ(read_text(run_json("20261212T135216Z")), before);
}

// The same with a real read-only file system: before, the daemon did not start at all.
TEST_F(RunRecordTest, ReadOnlyMountStartsReadOnly) {
  if (!mount_state_tmpfs("size=1m")) GTEST_SKIP() << "mounting a tmpfs needs CAP_SYS_ADMIN: " << std::strerror(errno);
  write_running_run(state, "20261212T135216Z");
  const std::string before = read_text(run_json("20261212T135216Z"));
  ASSERT_EQ(::mount(nullptr, state.c_str(), nullptr, MS_REMOUNT | MS_RDONLY, nullptr), 0) << std::strerror(errno);
  start_cell();
  ASSERT_NO_THROW(start_service());
  rpc::Client c(config.daemon.socket_path);
  EXPECT_EQ(c.call("status")["daemon"]["state_dir_writable"], false);
  EXPECT_THROW(c.call("calibration.start"), rpc::CallError);
  EXPECT_EQ(read_text(run_json("20261212T135216Z")), before);
}

// A second daemon with the same configuration during a run: refused by the lock, the live run's
// run.json untouched.
TEST_F(RunRecordTest, SecondDaemonIsRefusedAndTouchesNothing) {
  start_cell();
  start_service();
  wait_devices_ready();
  rpc::Client c(config.daemon.socket_path, 30s);
  c.call("subscribe", {{"topics", {"run.progress", "run.finished"}}});
  const std::string id = c.call("calibration.start")["run"];
  bool tried = false;
  std::string refusal;
  std::string state_after;
  wait_finished(c, [&](const json& p) {
    if (tried || p["stage"] != "pose done") return;
    tried = true;
    on_loop([&] {
      try {
        Service second(io, config, service_options());
        second.start();
      } catch (const BusyError& e) {
        refusal = e.what();
      } catch (const std::exception& e) {
        refusal = std::string("not a BusyError: ") + e.what();
      }
      // run.json is replaced atomically: a read sees the run's last write or the second daemon's.
      state_after = read_json(run_json(id))["state"];
      return 0;
    });
    c.call("calibration.cancel");
  });
  ASSERT_TRUE(tried);
  EXPECT_THAT(refusal, HasSubstr("in use by another handeyed (pid " + std::to_string(::getpid()) + ")"));
  EXPECT_EQ(state_after, "running");
  EXPECT_EQ(read_json(run_json(id))["state"], "cancelled");
}

// The temporary files of atomic writes a SIGKILL left are removed at the next start; nothing else is.
TEST_F(RunRecordTest, TempFilesOfAKilledDaemonAreRemovedAtStart) {
  write_running_run(state, "20261212T135216Z");
  const fs::path run = state / "runs" / "20261212T135216Z";
  for (const auto& temp :
       {run / ".run.json.Ab12Cd", run / ".dataset.json.zZ9yY8", state / "runs" / "..write-probe.q1w2e3"}) {
    std::ofstream(temp) << "half a file";
  }
  std::ofstream(run / "notes.txt") << "kept";
  std::ofstream(run / ".hidden") << "kept";
  start_cell();
  start_service();
  EXPECT_FALSE(fs::exists(run / ".run.json.Ab12Cd"));
  EXPECT_FALSE(fs::exists(run / ".dataset.json.zZ9yY8"));
  EXPECT_FALSE(fs::exists(state / "runs" / "..write-probe.q1w2e3"));
  EXPECT_TRUE(fs::exists(run / "notes.txt"));
  EXPECT_TRUE(fs::exists(run / ".hidden"));
  EXPECT_EQ(read_json(run / "run.json")["state"], "interrupted");
}

TEST(AtomicWriteTemps, NamesOfTheTemporaryFiles) {
  EXPECT_TRUE(is_atomic_write_temp(".run.json.Ab12Cd"));
  EXPECT_FALSE(is_atomic_write_temp("run.json"));
  EXPECT_FALSE(is_atomic_write_temp(".run.json"));
  EXPECT_FALSE(is_atomic_write_temp(".end-reserve"));
  EXPECT_FALSE(is_atomic_write_temp(".run.json.Ab-2Cd"));
  EXPECT_FALSE(is_atomic_write_temp("..Ab12Cd"));
}

// The first calibration.start while the robot is still connecting waits for it, then starts.
TEST_F(RunRecordTest, CalibrationStartWaitsForADeviceThatIsConnecting) {
  start_cell();
  auto held = on_loop([&] { return std::make_shared<HeldLink>(io); });
  const auto cell_robot_port = config.robot.port;
  config.robot.port = held->port();
  start_service();
  rpc::Client watcher(config.daemon.socket_path);
  const auto requests_before = watcher.call("status")["daemon"]["requests"].get<int>();
  rpc::Client c(config.daemon.socket_path, 30s);
  c.send_line(R"({"jsonrpc":"2.0","id":1,"method":"calibration.start"})");
  // The daemon has read the request (its request counter, which counts these status calls too)
  // while the robot cannot be ready: its link is held.
  int calls = 0;
  while (watcher.call("status")["daemon"]["requests"].get<int>() < requests_before + ++calls + 1) {
  }
  EXPECT_EQ(watcher.call("status")["robot"]["state"], "connecting");
  on_loop([&] {
    held->forward(cell_robot_port);
    return 0;
  });
  const json reply = reply_of(c, 20s);
  ASSERT_TRUE(reply.contains("result")) << reply.dump();
  EXPECT_TRUE(reply["result"].contains("run"));
  c.call("calibration.cancel");
}

// A device that stays connecting: the wait is bounded, then the call is refused naming the state.
TEST_F(RunRecordTest, TheWaitForAConnectingDeviceIsBounded) {
  start_cell();
  auto held = on_loop([&] { return std::make_shared<HeldLink>(io); });
  config.robot.port = held->port();
  auto so = service_options();
  so.device_connect_wait = 300ms;
  start_service(so);
  rpc::Client c(config.daemon.socket_path);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    c.call("robot.pose");
    ADD_FAILURE() << "robot.pose answered without a robot";
  } catch (const rpc::CallError& e) {
    EXPECT_EQ(e.code(), -32001);
    EXPECT_THAT(e.what(), HasSubstr("the robot is connecting"));
  }
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 300ms);
}

// Bad params are refused at once while a device is still connecting: the wait for the device comes
// after them. The wait here outlasts the client's timeout, so a wait first would time the call out.
TEST_F(RunRecordTest, BadParamsAreRefusedWithoutWaitingForAConnectingDevice) {
  start_cell();
  auto held = on_loop([&] { return std::make_shared<HeldLink>(io); });
  config.robot.port = held->port();
  config.robot.allow_manual_motion = true;
  auto so = service_options();
  so.device_connect_wait = 120s;
  start_service(so);
  rpc::Client c(config.daemon.socket_path, 20s);
  const auto refused = [&](const char* method, const json& params) -> std::string {
    try {
      c.call(method, params);
    } catch (const rpc::CallError& e) {
      return std::to_string(e.code()) + " " + e.what();
    }
    return "answered";
  };
  EXPECT_THAT(
      refused("robot.move", {{"position_mm", {400, 0, 300}}, {"quaternion", {0, 0, 1, 0}}, {"speed_mm_s", 1e9}}),
      HasSubstr("params.speed_mm_s"));
  EXPECT_THAT(refused("robot.move", {{"position_mm", {400, 0, 300}}, {"quaternion", {0, 0, 1, 0}}, {"speed", 5}}),
              HasSubstr("params.speed"));
  EXPECT_THAT(refused("sensor.capture", {{"count", 0}}), HasSubstr("params.count"));
  EXPECT_THAT(refused("calibration.start", {{"two_stage", "yes"}}), HasSubstr("params.two_stage"));
  EXPECT_THAT(refused("calibration.verify", {{"poses", 0}}), HasSubstr("params.poses"));
  EXPECT_EQ(c.call("status")["robot"]["state"], "connecting");
}

}  // namespace
}  // namespace handeye
