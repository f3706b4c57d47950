// The handeyed binary under a fake systemd: NOTIFY_SOCKET is a datagram socket of this test,
// WATCHDOG_USEC is set. READY=1 comes once the control socket answers, WATCHDOG=1 at half the
// interval, SIGHUP reloads (a bad file refused, the old config kept), SIGTERM sends STOPPING=1
// and exits 0; with LISTEN_FDS the daemon serves the socket it was handed.
#include "handeye/rpc/client.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace handeye {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

// A loopback TCP port nobody listens on (bound, then closed).
int closed_port() {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  socklen_t len = sizeof(a);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

int unix_socket(int type, const std::string& path) {
  int fd = ::socket(AF_UNIX, type, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strcpy(a.sun_path, path.c_str());
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) return -1;
  return fd;
}

class HandeyedProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() / ("handeyed_systemd_" + std::to_string(::getpid()) + "_" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
    socket_path = (dir / "h.sock").string();
    notify_fd = unix_socket(SOCK_DGRAM, (dir / "notify").string());
    ASSERT_GE(notify_fd, 0);
    write_config("info");
  }
  void TearDown() override {
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
    ::close(notify_fd);
    fs::remove_all(dir);
  }
  void write_config(const std::string& log_level) {
    const json config = {{"log_level", log_level},
                         {"daemon", {{"socket_path", socket_path}, {"state_dir", (dir / "state").string()}}},
                         {"sensor",
                          {{"host", "127.0.0.1"},
                           {"control_port", sensor_port},
                           {"data_port", sensor_port},
                           {"health_port", sensor_port}}},
                         {"robot", {{"host", "127.0.0.1"}, {"port", robot_port}}}};
    std::ofstream(dir / "handeyed.json") << config.dump(2);
  }
  void spawn(int listen_fd = -1) {
    pid = ::fork();
    if (pid == 0) {
      ::setenv("NOTIFY_SOCKET", (dir / "notify").c_str(), 1);
      ::setenv("WATCHDOG_USEC", "400000", 1);
      if (listen_fd >= 0) {
        ::dup2(listen_fd, 3);
        ::setenv("LISTEN_FDS", "1", 1);
        ::setenv("LISTEN_PID", std::to_string(::getpid()).c_str(), 1);
      }
      const std::string binary = std::string(HANDEYE_BINARY_DIR) + "/bin/handeyed";
      const std::string config = (dir / "handeyed.json").string();
      ::execl(binary.c_str(), binary.c_str(), "--config", config.c_str(), "--log-level", "warn", nullptr);
      ::_exit(127);
    }
    ASSERT_GT(pid, 0);
  }
  // The next datagram within `timeout`, or empty.
  std::string next_notification(std::chrono::milliseconds timeout) {
    pollfd p{notify_fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return {};
    char buf[4096];
    const ssize_t n = ::recv(notify_fd, buf, sizeof(buf), 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
  }
  // Datagrams until one contains `what`; they are all returned.
  std::vector<std::string> until(const std::string& what, std::chrono::milliseconds timeout) {
    std::vector<std::string> got;
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      auto m = next_notification(100ms);
      if (m.empty()) continue;
      got.push_back(m);
      if (m.find(what) != std::string::npos) break;
    }
    return got;
  }
  static bool contains(const std::vector<std::string>& list, const std::string& what) {
    for (const auto& m : list) {
      if (m.find(what) != std::string::npos) return true;
    }
    return false;
  }
  int wait_exit(std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      int status = 0;
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        pid = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(20ms);
    }
    return -1;
  }

  fs::path dir;
  std::string socket_path;
  int notify_fd = -1;
  int sensor_port = closed_port();
  int robot_port = closed_port();
  pid_t pid = -1;
};

TEST_F(HandeyedProcess, ReadyWatchdogReloadAndStop) {
  spawn();
  const auto before_ready = until("READY=1", 10s);
  ASSERT_TRUE(contains(before_ready, "READY=1")) << "no READY=1";
  // READY=1 means the control socket is bound: it answers at once.
  rpc::Client client(socket_path);
  EXPECT_EQ(client.call("status")["daemon"]["state"], "idle");
  EXPECT_EQ(client.call("status")["daemon"]["systemd"]["notify"], true);

  // WATCHDOG=1 at half of 400 ms: at least 4 in one second.
  int pings = 0;
  const auto end = std::chrono::steady_clock::now() + 1s;
  while (std::chrono::steady_clock::now() < end) {
    if (next_notification(100ms).find("WATCHDOG=1") != std::string::npos) ++pings;
  }
  EXPECT_GE(pings, 4);
  EXPECT_LE(pings, 8);

  // A bad file on SIGHUP is refused; the old configuration stays.
  std::ofstream(dir / "handeyed.json") << R"({"robot": {"port": "x"}})";
  ::kill(pid, SIGHUP);
  auto reload = until("READY=1", 5s);
  EXPECT_TRUE(contains(reload, "RELOADING=1"));
  EXPECT_TRUE(contains(reload, "reload refused")) << (reload.empty() ? "" : reload.back());
  EXPECT_EQ(client.call("config.get")["robot"]["port"], robot_port);
  // A good one is taken.
  write_config("debug");
  ::kill(pid, SIGHUP);
  reload = until("READY=1", 5s);
  EXPECT_TRUE(contains(reload, "STATUS=reloaded"));
  EXPECT_EQ(client.call("config.get")["log_level"], "debug");

  ::kill(pid, SIGTERM);
  EXPECT_TRUE(contains(until("STOPPING=1", 5s), "STOPPING=1"));
  EXPECT_EQ(wait_exit(10s), 0);
  EXPECT_FALSE(fs::exists(socket_path));
}

TEST_F(HandeyedProcess, ServesTheSocketSystemdPasses) {
  const std::string activated = (dir / "activated.sock").string();
  const int listen_fd = unix_socket(SOCK_STREAM, activated);
  ASSERT_GE(listen_fd, 0);
  ASSERT_EQ(::listen(listen_fd, 16), 0);
  spawn(listen_fd);
  ::close(listen_fd);
  ASSERT_TRUE(contains(until("READY=1", 10s), "READY=1"));
  rpc::Client client(activated);
  EXPECT_EQ(client.call("status")["daemon"]["socket"], activated);
  EXPECT_FALSE(fs::exists(socket_path)) << "the configured path is not used under socket activation";
  ::kill(pid, SIGTERM);
  EXPECT_EQ(wait_exit(10s), 0);
  EXPECT_TRUE(fs::exists(activated)) << "the activated socket is systemd's to remove";
}

TEST_F(HandeyedProcess, RefusesToStartOnALiveSocket) {
  spawn();
  ASSERT_TRUE(contains(until("READY=1", 10s), "READY=1"));
  const pid_t first = pid;
  spawn();
  EXPECT_EQ(wait_exit(10s), 1) << "a second daemon on the same socket must fail";
  pid = first;
  rpc::Client client(socket_path);
  EXPECT_EQ(client.call("status")["daemon"]["pid"], first);
}

}  // namespace
}  // namespace handeye
