#pragma once
// The robot's commissioning check (docs/commissioning.md): connect to the RAPID server module with
// the ABB driver and run, in order, reachable, HELLO and version, ping latency, pose and joints,
// and reach of every pose of the plan (CalcJointT, nothing moves). With `move`, then: a short slow
// linear move inside the workspace and back, STOP during a move, an over-long line refused, and
// the heartbeat stop (the check goes silent in the middle of a slow move and the module must stop
// the robot and hang up). Every move starts from where the robot stands, stays within
// move_distance_mm of it inside the configured workspace, and ends back there.
#include "handeye/abb/client.h"
#include "handeye/check/check_report.h"

#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/awaitable.hpp>

#include <chrono>
#include <string>
#include <vector>

namespace handeye::check {

struct PlanTarget {
  std::string label;
  abb::FlangePose flange;
};

struct RobotCheckOptions {
  abb::ClientOptions client;
  std::vector<PlanTarget> plan;  // empty: the reach step says so and passes nothing
  bool move = false;
  double move_distance_mm = 10.0;
  double move_speed_mm_s = 10.0;
  int pings = 10;
  std::chrono::milliseconds max_ping{250};  // the module answers within its RAPID cycle and 0.1 s lag
  // The module's HEARTBEAT (5 s) and how much longer the check waits for it to hang up.
  std::chrono::milliseconds heartbeat{5000};
  std::chrono::milliseconds heartbeat_margin{2000};
};

boost::asio::awaitable<CheckReport> check_robot(boost::asio::any_io_executor executor, RobotCheckOptions options);

}  // namespace handeye::check
