// DeviceOwner: the exclusive-use guard and device lifetimes, with fake devices that count their
// own construction and destruction (under ASan a use after free here is a crash).
#include "handeye/devices/device_owner.h"
#include "handeye/common/errors.h"
#include "handeye/common/run_blocking.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>

#include <memory>

using namespace handeye;
using namespace handeye::devices;
using namespace std::chrono_literals;
using testing::HasSubstr;

namespace {

struct Census {
  int sensors_made = 0;
  int sensors_alive = 0;
  int robots_made = 0;
  int robots_alive = 0;
  int closes = 0;
};

class FakeSensor final : public Sensor {
 public:
  FakeSensor(Census& census, std::string host) : census_(census), host_(std::move(host)) {
    ++census_.sensors_made;
    ++census_.sensors_alive;
  }
  ~FakeSensor() override { --census_.sensors_alive; }
  void start() override { set(State::ready); }
  void close() override {
    ++census_.closes;
    set(State::disconnected);
  }
  Status status() const override { return status_; }
  nlohmann::json info() const override { return {{"host", host_}}; }
  boost::asio::awaitable<void> wait_ready(std::chrono::milliseconds) override { co_return; }
  boost::asio::awaitable<std::vector<gocator::Profile>> capture(std::size_t n, std::chrono::milliseconds) override {
    co_return std::vector<gocator::Profile>(n);
  }
  void on_state_change(StateCallback callback) override { callback_ = std::move(callback); }
  void set(State state) {
    status_.state = state;
    if (callback_) callback_(status_);
  }
  const std::string& host() const { return host_; }

 private:
  Census& census_;
  std::string host_;
  Status status_;
  StateCallback callback_;
};

class FakeRobot final : public Robot {
 public:
  explicit FakeRobot(Census& census) : census_(census) {
    ++census_.robots_made;
    ++census_.robots_alive;
  }
  ~FakeRobot() override { --census_.robots_alive; }
  void start() override { set(State::ready); }
  void close() override { set(State::disconnected); }
  Status status() const override { return status_; }
  nlohmann::json info() const override { return nlohmann::json::object(); }
  std::optional<abb::FlangePose> last_pose() const override { return std::nullopt; }
  boost::asio::awaitable<void> wait_ready(std::chrono::milliseconds) override { co_return; }
  boost::asio::awaitable<abb::FlangePose> pose() override { co_return abb::FlangePose{}; }
  boost::asio::awaitable<bool> reachable(const abb::FlangePose&) override { co_return true; }
  boost::asio::awaitable<abb::FlangePose> move(const abb::FlangePose& target, abb::MoveKind, double) override {
    co_return target;
  }
  boost::asio::awaitable<void> stop() override { co_return; }
  boost::asio::awaitable<abb::FlangePose> set_tool(const abb::FlangePose& frame) override { co_return frame; }
  std::uint64_t links_lost() const override { return 0; }
  void on_state_change(StateCallback callback) override { callback_ = std::move(callback); }
  void set(State state) {
    status_.state = state;
    if (callback_) callback_(status_);
  }

 private:
  Census& census_;
  Status status_;
  StateCallback callback_;
};

struct Rig {
  boost::asio::io_context io;
  Census census;
  std::unique_ptr<DeviceOwner> owner;
  Rig() {
    SensorConfig sensor;
    sensor.host = "first";
    owner = std::make_unique<DeviceOwner>(
        io.get_executor(), sensor, RobotConfig{},
        [this](boost::asio::any_io_executor, const SensorConfig& s, const RobotConfig&) {
          return DeviceSet{std::make_shared<FakeSensor>(census, s.host), std::make_shared<FakeRobot>(census)};
        });
    owner->start();
  }
  std::size_t run_capture_on(const DeviceOwner::Lease& lease) {
    return run_blocking(io, lease.sensor().capture(4, 1s)).size();
  }
  static SensorConfig sensor_at(const std::string& host) {
    SensorConfig s;
    s.host = host;
    return s;
  }
};

}  // namespace

TEST(DeviceOwner, OneLeaseAtATimeAndTheRefusalNamesTheHolder) {
  Rig rig;
  auto lease = rig.owner->acquire(Use::manual_move, "a manual move by client 3");
  EXPECT_EQ(rig.owner->holder(), "a manual move by client 3");
  try {
    (void)rig.owner->acquire(Use::calibration_run, "calibration run X");
    FAIL() << "a second lease was given";
  } catch (const BusyError& e) {
    EXPECT_THAT(e.what(), HasSubstr("calibration run refused: a manual move by client 3"));
  }
  lease.release();
  EXPECT_FALSE(rig.owner->holder());
  EXPECT_NO_THROW((void)rig.owner->acquire(Use::calibration_run, "calibration run X"));
}

TEST(DeviceOwner, AReloadDuringALeaseKeepsTheLeasedDevicesAliveAndAppliesWhenItEnds) {
  Rig rig;
  auto lease = rig.owner->acquire(Use::capture, "a capture");
  auto* leased = &dynamic_cast<FakeSensor&>(lease.sensor());
  EXPECT_FALSE(rig.owner->reconfigure(Rig::sensor_at("second"), RobotConfig{}));
  EXPECT_TRUE(rig.owner->reconfigure_pending());
  // Nothing was rebuilt under the capture's feet: the same object, still alive, still the one
  // the owner hands out.
  EXPECT_EQ(rig.census.sensors_made, 1);
  EXPECT_EQ(leased->host(), "first");
  EXPECT_EQ(rig.owner->sensor().get(), leased);
  EXPECT_EQ(rig.run_capture_on(lease), 4u);
  lease.release();
  EXPECT_EQ(rig.census.sensors_made, 2);
  EXPECT_EQ(dynamic_cast<FakeSensor&>(*rig.owner->sensor()).host(), "second");
  EXPECT_EQ(rig.census.sensors_alive, 1);  // the first one is gone once nobody holds it
}

TEST(DeviceOwner, ALeaseOutlivingItsOwnerStillHoldsLiveDevices) {
  Rig rig;
  auto lease = rig.owner->acquire(Use::verify_run, "verify run Y");
  rig.owner.reset();
  EXPECT_EQ(rig.census.sensors_alive, 1);
  EXPECT_EQ(lease.sensor().status().state, State::disconnected);  // closed, not freed
  lease.release();
  EXPECT_EQ(rig.census.sensors_alive, 0);
  EXPECT_EQ(rig.census.robots_alive, 0);
}

TEST(DeviceOwner, WaitUsableWakesOnTheStateChangeNotOnAPoll) {
  Rig rig;
  auto lease = rig.owner->acquire(Use::calibration_run, "calibration run Z");
  auto& sensor = dynamic_cast<FakeSensor&>(lease.sensor());
  sensor.set(State::connecting);
  bool done = false;
  bool usable = false;
  boost::asio::co_spawn(
      rig.io,
      [&]() -> boost::asio::awaitable<void> {
        usable = co_await lease.wait_usable(10min);
        done = true;
      },
      [](std::exception_ptr e) {
        if (e) std::rethrow_exception(e);
      });
  rig.io.run_for(50ms);
  EXPECT_FALSE(done);
  // Nothing but the event can end a ten-minute wait within this test.
  boost::asio::post(rig.io, [&] { sensor.set(State::ready); });
  rig.io.run_for(1s);
  EXPECT_TRUE(done);
  EXPECT_TRUE(usable);
}

TEST(DeviceOwner, WaitUsableEndsOnWakeWhenAskedToStop) {
  Rig rig;
  auto lease = rig.owner->acquire(Use::calibration_run, "calibration run Z");
  dynamic_cast<FakeSensor&>(lease.sensor()).set(State::connecting);
  bool stop = false;
  std::optional<bool> usable;
  boost::asio::co_spawn(
      rig.io,
      [&]() -> boost::asio::awaitable<void> { usable = co_await lease.wait_usable(10min, [&] { return stop; }); },
      [](std::exception_ptr e) {
        if (e) std::rethrow_exception(e);
      });
  rig.io.run_for(20ms);
  EXPECT_FALSE(usable);
  stop = true;
  lease.wake();
  rig.io.run_for(1s);
  ASSERT_TRUE(usable);
  EXPECT_FALSE(*usable);
}
