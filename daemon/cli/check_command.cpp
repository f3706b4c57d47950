// `handeye sensor check` and `handeye robot check`: the commissioning checks (docs/commissioning.md)
// straight on the devices, without handeyed. A table of pass/fail lines on stdout (or JSON with
// --json); exit 1 when a check fails, so that a script can stop at the first bad device.
#include "command.h"
#include "handeye/check/robot_check.h"
#include "handeye/check/sensor_check.h"
#include "handeye/common/run_blocking.h"
#include "handeye/devices/devices.h"
#include "handeye/io/config.h"
#include "handeye/run/pose_plan.h"

#include <boost/asio/io_context.hpp>

#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace handeye::cli {
namespace {

struct SensorCheckArgs {
  std::string host;
  std::optional<std::uint16_t> control_port, data_port, health_port;
  std::string config_file;
  std::size_t profiles = 50;
  std::optional<int> timeout_ms;
  bool json = false;
};

struct RobotCheckArgs {
  std::string plan_file;
  bool move = false;
  double move_mm = 10.0;
  double move_speed = 10.0;
  int heartbeat_ms = 5000;
  bool json = false;
};

int print(const check::CheckReport& report, bool json) {
  if (json) {
    std::cout << check::to_json(report).dump() << "\n";
  } else {
    std::cout << check::format_table(report);
  }
  return report.passed() ? kOk : kFailed;
}

Config config_from(const std::string& file) {
  return file.empty() ? Config{} : load_config_file(file);
}

int run_sensor_check(const SensorCheckArgs& args) {
  const Config config = config_from(args.config_file);
  check::SensorCheckOptions o;
  o.client = devices::gocator_client_config(config.sensor);
  o.client.host = args.host;
  if (args.control_port) o.client.control_port = *args.control_port;
  if (args.data_port) o.client.data_port = *args.data_port;
  if (args.health_port) o.client.health_port = *args.health_port;
  if (args.timeout_ms)
    o.client.connect_timeout = o.client.command_timeout = std::chrono::milliseconds(*args.timeout_ms);
  o.profiles = args.profiles;
  boost::asio::io_context io;
  return print(run_blocking(io, check::check_sensor(io.get_executor(), o)), args.json);
}

// The parent `robot` command's options: --host, --port, --config, --timeout-ms and the limits.
template <class T>
std::optional<T> option_of(CLI::App& robot, const std::string& name) {
  auto* opt = robot.get_option(name);
  if (opt->count() == 0) return std::nullopt;
  return opt->as<T>();
}

int run_robot_check(CLI::App& robot, const RobotCheckArgs& args) {
  const auto config_file = option_of<std::string>(robot, "--config");
  const Config config = config_from(config_file.value_or(""));
  check::RobotCheckOptions o;
  o.client = devices::abb_client_options(config.robot);
  o.client.host = robot.get_option("--host")->as<std::string>();
  if (const auto port = option_of<std::uint16_t>(robot, "--port")) o.client.port = *port;
  if (const auto t = option_of<int>(robot, "--timeout-ms"))
    o.client.request_timeout = o.client.connect_timeout = std::chrono::milliseconds(*t);
  if (const auto v = option_of<double>(robot, "--max-speed")) o.client.limits.max_speed_mm_s = *v;
  if (const auto v = option_of<std::vector<double>>(robot, "--workspace-min"))
    std::copy_n(v->begin(), 3, o.client.limits.workspace.min_mm.begin());
  if (const auto v = option_of<std::vector<double>>(robot, "--workspace-max"))
    std::copy_n(v->begin(), 3, o.client.limits.workspace.max_mm.begin());
  // The plan: a plan file, else the configuration's (only with --config: the built-in defaults
  // describe no real cell).
  std::optional<PosePlan> plan;
  WorkspaceConfig workspace{o.client.limits.workspace.min_mm, o.client.limits.workspace.max_mm};
  if (!args.plan_file.empty()) {
    plan = load_pose_plan_file(args.plan_file, workspace);
  } else if (config_file) {
    plan = make_pose_plan(config.calibration, config.robot);
  }
  if (plan) {
    for (const auto& p : plan->poses) o.plan.push_back({p.label, p.flange});
  }
  o.move = args.move;
  o.move_distance_mm = args.move_mm;
  o.move_speed_mm_s = args.move_speed;
  o.heartbeat = std::chrono::milliseconds(args.heartbeat_ms);
  boost::asio::io_context io;
  return print(run_blocking(io, check::check_robot(io.get_executor(), o)), args.json);
}

}  // namespace

void add_check_commands(CLI::App& root, Runner& selected) {
  auto sensor_args = std::make_shared<SensorCheckArgs>();
  auto* sensor = root.add_subcommand("sensor", "Gocator commissioning (no daemon)");
  sensor->require_subcommand(1);
  auto* sc = sensor->add_subcommand("check", "Run the sensor's acceptance sequence; exit 1 if a check fails");
  sc->add_option("--host", sensor_args->host, "Sensor address")->required();
  sc->add_option("--control-port", sensor_args->control_port, "Control channel port (default 3190)");
  sc->add_option("--data-port", sensor_args->data_port, "Data channel port (default 3196)");
  sc->add_option("--health-port", sensor_args->health_port, "Health channel port (default 3194)");
  sc->add_option("--config", sensor_args->config_file, "handeyed configuration (sensor login, timeouts)")
      ->check(CLI::ExistingFile);
  sc->add_option("--profiles", sensor_args->profiles, "Profiles to capture")
      ->capture_default_str()
      ->check(CLI::Range(2, 100000));
  sc->add_option("--timeout-ms", sensor_args->timeout_ms, "Timeout of each command")->check(CLI::Range(100, 600000));
  sc->add_flag("--json", sensor_args->json, "Print the report as JSON");
  sc->callback([&selected, sensor_args] { selected = [sensor_args] { return run_sensor_check(*sensor_args); }; });

  // `robot check` joins the `robot` command (robot_command.cpp) and uses its connection options,
  // which may also follow the subcommand: `handeye robot check --host H`.
  auto* robot = root.get_subcommand("robot");
  robot->fallthrough();
  auto robot_args = std::make_shared<RobotCheckArgs>();
  auto* rc = robot->add_subcommand("check", "Run the robot's acceptance sequence; exit 1 if a check fails");
  rc->add_flag("--move", robot_args->move,
               "Also move: a short slow move and back, STOP during a move, an over-long line, the heartbeat stop");
  rc->add_option("--plan", robot_args->plan_file, "Pose plan file to check the reach of (default: the --config's plan)")
      ->check(CLI::ExistingFile);
  rc->add_option("--move-mm", robot_args->move_mm, "Length of the check's moves")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 50.0));
  rc->add_option("--move-speed", robot_args->move_speed, "Speed of the check's moves, mm/s")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 50.0));
  rc->add_option("--heartbeat-ms", robot_args->heartbeat_ms, "The module's HEARTBEAT")
      ->capture_default_str()
      ->check(CLI::Range(100, 60000));
  rc->add_flag("--json", robot_args->json, "Print the report as JSON");
  rc->callback([&selected, robot, robot_args] {
    selected = [robot, robot_args] { return run_robot_check(*robot, *robot_args); };
  });
}

}  // namespace handeye::cli
