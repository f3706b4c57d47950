#pragma once
// sensor.check and robot.check: the commissioning checks (handeye/check) on the daemon's
// configured devices. The check takes the devices' lease, closes the daemon's own connection to the
// device it checks (the RAPID module serves one client at a time), runs the check with a client of
// its own on the configured settings, and the devices are rebuilt from the same settings when the
// lease ends.
#include "handeye/rpc/dispatch.h"

#include <boost/asio/awaitable.hpp>
#include <nlohmann/json.hpp>

namespace handeye {

struct ServiceCore;

// params: {"profiles": N (2..10000, default 50)}. Result: the report (check::to_json).
boost::asio::awaitable<nlohmann::json> sensor_check(ServiceCore& core, const nlohmann::json& params,
                                                    const rpc::Caller& caller);
// params: {"move": bool (default false; true needs robot.allow_manual_motion)}. Result: the report.
boost::asio::awaitable<nlohmann::json> robot_check(ServiceCore& core, const nlohmann::json& params,
                                                   const rpc::Caller& caller);

}  // namespace handeye
