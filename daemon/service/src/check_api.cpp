#include "check_api.h"

#include "handeye/check/robot_check.h"
#include "handeye/check/sensor_check.h"
#include "handeye/common/json_reader.h"
#include "handeye/devices/devices.h"
#include "handeye/run/pose_plan.h"
#include "service_core.h"

#include <spdlog/spdlog.h>

namespace handeye {

namespace asio = boost::asio;
using nlohmann::json;

namespace {

// The lease for the check, with the daemon's connection to `device` closed; the devices are
// rebuilt from the current settings when the lease ends (DeviceOwner applies pending settings then).
devices::DeviceOwner::Lease take_devices(ServiceCore& s, devices::Device device, const std::string& method) {
  auto lease = s.acquire(devices::Use::commissioning_check, std::string("a ") + method, method);
  if (device == devices::Device::robot) {
    lease.robot().close();
  } else {
    lease.sensor().close();
  }
  s.devices.reconfigure(s.config.current().sensor, s.config.current().robot);
  return lease;
}

}  // namespace

asio::awaitable<json> sensor_check(ServiceCore& s, const json& p, const rpc::Caller&) {
  JsonObjectReader r(rpc::object_params(p), "params");
  int profiles = 50;
  r.read("profiles", profiles, 2, 10000);
  r.finish();
  check::SensorCheckOptions o;
  o.client = devices::gocator_client_config(s.config.current().sensor);
  o.profiles = static_cast<std::size_t>(profiles);
  auto lease = take_devices(s, devices::Device::sensor, "sensor.check");
  auto run = check::check_sensor(s.io.get_executor(), o);
  const auto report = co_await std::move(run);
  spdlog::info("sensor.check: {}", report.passed() ? "passed" : "failed");
  co_return check::to_json(report);
}

asio::awaitable<json> robot_check(ServiceCore& s, const json& p, const rpc::Caller& caller) {
  JsonObjectReader r(rpc::object_params(p), "params");
  bool move = false;
  r.read("move", move);
  r.finish();
  const Config config = s.config.current();
  if (move && !config.robot.allow_manual_motion) {
    throw rpc::server_error(rpc::ServerError::motion_not_allowed,
                            "robot.check with move: manual motion is disabled (robot.allow_manual_motion is false in "
                            "the configuration)");
  }
  check::RobotCheckOptions o;
  o.client = devices::abb_client_options(config.robot);
  o.move = move;
  std::string plan_error;
  try {
    for (const auto& pose : make_pose_plan(config.calibration, config.robot).poses) {
      o.plan.push_back({pose.label, pose.flange});
    }
  } catch (const std::exception& e) {
    plan_error = e.what();
  }
  auto lease = take_devices(s, devices::Device::robot, "robot.check");
  if (move) {
    spdlog::info("robot.check with moves by {}", caller.describe());
    o.stop = std::make_shared<check::CheckStop>();
    s.runs.robot_check_started(o.stop);
  }
  auto run = check::check_robot(s.io.get_executor(), o);
  auto report = co_await std::move(run);
  if (move) s.runs.robot_check_ended();
  if (!plan_error.empty()) {
    if (auto* line = report.find("reach of the plan")) {
      *line = {line->name, check::Verdict::fail, "the configured plan cannot be made: " + plan_error,
               "correct the calibration section of the configuration"};
    }
  }
  spdlog::info("robot.check: {}", report.passed() ? "passed" : "failed");
  co_return check::to_json(report);
}

}  // namespace handeye
