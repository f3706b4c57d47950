#include "handeye/devices/device_owner.h"

#include "handeye/common/errors.h"
#include "handeye/common/wake_signal.h"

#include <spdlog/spdlog.h>

namespace handeye::devices {

const char* to_string(Device device) {
  return device == Device::sensor ? "sensor" : "robot";
}

const char* to_string(Use use) {
  switch (use) {
    case Use::calibration_run:
      return "calibration run";
    case Use::verify_run:
      return "verify run";
    case Use::manual_move:
      return "manual move";
    case Use::capture:
      return "capture";
    case Use::commissioning_check:
      return "commissioning check";
    case Use::tool_write:
      return "tool write";
  }
  return "use";
}

DeviceFactory production_devices() {
  return [](const boost::asio::any_io_executor& executor, const SensorConfig& sensor, const RobotConfig& robot) {
    return DeviceSet{make_gocator_sensor(executor, sensor), make_abb_robot(executor, robot)};
  };
}

struct DeviceOwner::Impl : std::enable_shared_from_this<Impl> {
  Impl(boost::asio::any_io_executor ex, SensorConfig s, RobotConfig r, DeviceFactory f)
      : executor(std::move(ex)),
        sensor_config(std::move(s)),
        robot_config(std::move(r)),
        factory(std::move(f)),
        changed(executor) {}

  boost::asio::any_io_executor executor;
  SensorConfig sensor_config;
  RobotConfig robot_config;
  DeviceFactory factory;
  DeviceSet current;
  std::optional<std::string> holder;
  std::optional<Use> holder_use;
  bool pending = false;
  bool closed = false;
  StateCallback callback;
  WakeSignal changed;

  void make() {
    close_current();
    current = factory(executor, sensor_config, robot_config);
    // The callbacks hold the state weakly: a device outliving the owner calls nobody.
    std::weak_ptr<Impl> weak = shared_from_this();
    auto sensor = current.sensor.get();
    auto robot = current.robot.get();
    current.sensor->on_state_change([weak, sensor](const Status& s) {
      if (auto self = weak.lock()) self->state_changed(sensor, Device::sensor, s);
    });
    current.robot->on_state_change([weak, robot](const Status& s) {
      if (auto self = weak.lock()) self->state_changed(robot, Device::robot, s);
    });
    current.sensor->start();
    current.robot->start();
    pending = false;
  }

  void state_changed(const void* device, Device which, const Status& status) {
    // A closed device of an earlier configuration may still report its last words.
    if (device != current.sensor.get() && device != current.robot.get()) return;
    changed.notify_all();
    if (callback) callback(which, status);
  }

  void close_current() {
    if (current.sensor) current.sensor->close();
    if (current.robot) current.robot->close();
  }

  static boost::asio::awaitable<bool> wait_usable(std::shared_ptr<Impl> self, DeviceSet devices,
                                                  std::chrono::milliseconds timeout, std::function<bool()> stop) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (true) {
      if (devices.sensor && devices.sensor->status().usable() && devices.robot->status().usable()) co_return true;
      const auto now = std::chrono::steady_clock::now();
      if (self->closed || now >= until || (stop && stop())) co_return false;
      co_await self->changed.wait_for(until - now);
    }
  }

  static boost::asio::awaitable<void> wait_connecting(std::shared_ptr<Impl> self, bool sensor, bool robot,
                                                      std::chrono::milliseconds timeout) {
    auto on_its_way = [](const auto& device) {
      if (!device) return false;
      const auto state = device->status().state;
      return state == State::connecting || state == State::disconnected;
    };
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (true) {
      // Read anew at every wake-up: a reload may have brought new devices.
      const bool waiting = (sensor && on_its_way(self->current.sensor)) || (robot && on_its_way(self->current.robot));
      const auto now = std::chrono::steady_clock::now();
      if (!waiting || self->closed || !self->current.sensor || now >= until) co_return;
      co_await self->changed.wait_for(until - now);
    }
  }

  void released() {
    holder.reset();
    holder_use.reset();
    if (pending && !closed) {
      spdlog::info("devices: applying the new device settings now that the devices are free");
      make();
    }
  }
};

DeviceOwner::Lease& DeviceOwner::Lease::operator=(Lease&& other) noexcept {
  if (this != &other) {
    release();
    impl_ = std::move(other.impl_);
    devices_ = std::move(other.devices_);
  }
  return *this;
}

DeviceOwner::Lease::~Lease() {
  release();
}

void DeviceOwner::Lease::release() {
  // Let go of the devices first: the owner may rebuild them now, and the old ones must be able
  // to go with their last holder.
  DeviceSet held = std::move(devices_);
  devices_ = {};
  held = {};
  if (auto impl = std::move(impl_)) impl->released();
  impl_.reset();
}

void DeviceOwner::Lease::set_holder(std::string holder) const {
  if (impl_) impl_->holder = std::move(holder);
}

DeviceOwner::DeviceOwner(boost::asio::any_io_executor executor, SensorConfig sensor, RobotConfig robot,
                         DeviceFactory factory)
    : impl_(std::make_shared<Impl>(std::move(executor), std::move(sensor), std::move(robot), std::move(factory))) {}

DeviceOwner::~DeviceOwner() {
  // A destructor must not throw (it is noexcept, and may run while an exception unwinds): closing
  // the devices on the way out is best effort.
  try {
    close();
  } catch (...) {
  }
}

void DeviceOwner::start() {
  impl_->closed = false;
  impl_->make();
}

void DeviceOwner::close() {
  impl_->closed = true;
  impl_->close_current();
  impl_->changed.notify_all();
}

DeviceOwner::Lease DeviceOwner::acquire(Use use, std::string holder) {
  if (impl_->holder) throw BusyError(std::string(to_string(use)) + " refused: " + *impl_->holder);
  if (!impl_->current.sensor) throw BusyError(std::string(to_string(use)) + " refused: the devices are not started");
  impl_->holder = std::move(holder);
  impl_->holder_use = use;
  return Lease(impl_, impl_->current);
}

std::optional<std::string> DeviceOwner::holder() const {
  return impl_->holder;
}
std::optional<Use> DeviceOwner::holder_use() const {
  return impl_->holder_use;
}

bool DeviceOwner::reconfigure(const SensorConfig& sensor, const RobotConfig& robot) {
  impl_->sensor_config = sensor;
  impl_->robot_config = robot;
  if (impl_->holder) {
    impl_->pending = true;
    return false;
  }
  if (!impl_->closed) impl_->make();
  return true;
}

bool DeviceOwner::reconfigure_pending() const {
  return impl_->pending;
}

std::shared_ptr<Sensor> DeviceOwner::sensor() const {
  return impl_->current.sensor;
}
std::shared_ptr<Robot> DeviceOwner::robot() const {
  return impl_->current.robot;
}

void DeviceOwner::on_state_change(StateCallback callback) {
  impl_->callback = std::move(callback);
}

boost::asio::awaitable<bool> DeviceOwner::wait_usable(std::chrono::milliseconds timeout) {
  return Impl::wait_usable(impl_, impl_->current, timeout, {});
}

boost::asio::awaitable<void> DeviceOwner::wait_connecting(bool sensor, bool robot, std::chrono::milliseconds timeout) {
  return Impl::wait_connecting(impl_, sensor, robot, timeout);
}

boost::asio::awaitable<bool> DeviceOwner::Lease::wait_usable(std::chrono::milliseconds timeout,
                                                             std::function<bool()> stop) {
  return Impl::wait_usable(impl_, devices_, timeout, std::move(stop));
}

void DeviceOwner::Lease::wake() const {
  if (impl_) impl_->changed.notify_all();
}

}  // namespace handeye::devices
