#include "run_supervisor.h"

namespace handeye {

nlohmann::json RunSupervisor::stop(const std::string& reason, bool manual_move_held) {
  nlohmann::json result = {{"run", nullptr}, {"manual_move", false}, {"robot_check", false}};
  if (running()) {
    result["run"] = run_->id();
    run_->cancel(reason);
  } else if (manual_move_held) {
    result["manual_move"] = true;
    manual_move_stopped_by_ = reason;
  } else if (robot_check_stop_) {
    // The check's own connection closes now; the daemon's own is closed while the check runs.
    result["robot_check"] = true;
    robot_check_stop_->request(reason);
  }
  return result;
}

}  // namespace handeye
