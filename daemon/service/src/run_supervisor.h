#pragma once
// What moves the robot on the daemon's behalf, and what a stop request reaches: the current run
// (calibration or verify; kept after it ends for status and results), the cell's accepted X, the
// manual move in flight and a robot.check with moves. The control API and the stop sequence ask it;
// nothing else holds these. Used on the event loop only.
#include "handeye/check/robot_check.h"
#include "handeye/run/calibration_run.h"
#include "handeye/run/run_store.h"

#include <nlohmann/json.hpp>

#include <memory>
#include <optional>
#include <string>

namespace handeye {

class RunSupervisor {
 public:
  // The run last started (going or ended), or null before the first.
  const std::shared_ptr<CalibrationRun>& current() const { return run_; }
  bool running() const { return run_ && !run_->finished(); }
  // The run going, else null.
  std::shared_ptr<CalibrationRun> going() const { return running() ? run_ : nullptr; }
  // Whether `id` is the run last started (whose record the loop holds newer than its run.json).
  bool is_current(const std::string& id) const { return run_ && run_->id() == id; }
  void started(std::shared_ptr<CalibrationRun> run) { run_ = std::move(run); }

  // The cell's accepted X (calibration.accept), read from the store at start; the loop's copy.
  const std::optional<AcceptedRun>& accepted() const { return accepted_; }
  std::optional<std::string> accepted_id() const { return accepted_ ? std::optional(accepted_->run_id) : std::nullopt; }
  void accept(AcceptedRun accepted) { accepted_ = std::move(accepted); }

  // A manual move starts: whatever stopped the one before does not concern it.
  void manual_move_started() { manual_move_stopped_by_.reset(); }
  // Why the manual move in flight was stopped (robot.stop, SIGTERM), if it was.
  const std::optional<std::string>& manual_move_stopped_by() const { return manual_move_stopped_by_; }

  // While a robot.check with moves runs: its connections are its own, so a stop ends it here.
  void robot_check_started(std::shared_ptr<check::CheckStop> stop) { robot_check_stop_ = std::move(stop); }
  void robot_check_ended() { robot_check_stop_.reset(); }

  // Cancels the run going, or marks the manual move as stopped (when `manual_move_held`: the
  // devices' lease says a manual move holds them), or ends a robot check's moves, for `reason`.
  // The result says which: {"run": id or null, "manual_move": bool, "robot_check": bool}.
  nlohmann::json stop(const std::string& reason, bool manual_move_held);

 private:
  std::shared_ptr<CalibrationRun> run_;
  std::optional<AcceptedRun> accepted_;
  std::optional<std::string> manual_move_stopped_by_;
  std::shared_ptr<check::CheckStop> robot_check_stop_;
};

}  // namespace handeye
