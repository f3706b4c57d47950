// Stopping whatever moves the robot: robot.stop and SIGTERM share this.
#include "handeye/common/errors.h"
#include "service_core.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace handeye {

namespace asio = boost::asio;
using nlohmann::json;

asio::awaitable<json> ServiceCore::stop_motion(std::string reason) {
  auto self = shared_from_this();  // the core lives until STOP is answered
  json result = self->runs.stop(reason, self->devices.holder_use() == devices::Use::manual_move);
  spdlog::warn("robot stop ({}){}", reason,
               !result["run"].is_null() ? fmt::format(": cancelling run {}", result["run"].get<std::string>())
               : result["manual_move"].get<bool>() ? std::string(": stopping the manual move")
               : result["robot_check"].get<bool>() ? std::string(": ending the robot check's moves")
                                                   : std::string());
  // STOP goes out even when nothing of the daemon's moves: it costs nothing and the operator
  // asked for a stopped robot, not for the daemon's opinion of whether it moves.
  auto robot = self->devices.robot();
  const auto status = robot ? robot->status() : devices::Status{};
  if (robot && status.usable()) {
    try {
      // Named, not a temporary of the co_await: GCC 12 destroys those twice.
      auto sent = robot->stop();
      co_await std::move(sent);
      result["stop_sent"] = true;
    } catch (const Error& e) {
      result["stop_sent"] = false;
      result["stop_error"] = e.what();
    }
  } else {
    result["stop_sent"] = false;
    result["stop_error"] =
        fmt::format("the robot is {}{}; the controller stops the robot when its client goes away",
                    devices::to_string(status.state), status.reason.empty() ? "" : ": " + status.reason);
  }
  if (!result["stop_sent"].get<bool>())
    spdlog::warn("robot stop: STOP not sent: {}", result["stop_error"].get<std::string>());
  co_return result;
}

}  // namespace handeye
