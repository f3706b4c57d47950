#pragma once
// One scripted run on the two devices: a calibration (plan -> per pose: move fine, settle,
// capture K profiles, fit the arc, record -> optional coarse solve and re-plan -> solve) or a
// verification of a stored X (a few poses, the drift against it). The run writes its files as it
// goes (run_store.h, off the event loop) and reports progress through a callback; cancel() stops
// the robot and ends the run as cancelled, keeping what was recorded. The run holds its lease of
// the devices (device_owner.h) until it has ended, and is held by shared_ptr: its coroutines keep
// it alive.

#include "handeye/calib/dataset.h"
#include "handeye/devices/device_owner.h"
#include "handeye/io/config.h"
#include "handeye/run/pose_plan.h"
#include "handeye/run/run_store.h"

#include <Eigen/Geometry>
#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/awaitable.hpp>
#include <boost/asio/steady_timer.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace handeye::calib {
struct CalibrationOptions;
struct CalibrationResult;
}  // namespace handeye::calib

namespace handeye {

// The stored model a verification compares against.
struct StoredCalibration {
  std::string run_id;
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();
  Eigen::Vector3d sphere_centre_base = Eigen::Vector3d::Zero();
  double sphere_radius_mm = 12.7;
  double position_std_mm = 0.0;  // its claimed 1-sigma, largest per axis; 0 when not recorded
  double rotation_std_deg = 0.0;
};
// From a result.json of a calibration run; throws InputError naming the field (a claimed 1-sigma
// that is not a positive number among them).
StoredCalibration stored_calibration_from_result(const std::string& run_id, const nlohmann::json& result);

struct RunSetup {
  std::string id;
  RunKind kind = RunKind::calibration;
  Config config;  // a copy: a reload during the run does not change it
  PosePlan plan;
  bool plan_generated = true;               // false for a plan file: no two-stage re-plan
  std::optional<StoredCalibration> stored;  // verify runs
  nlohmann::json provenance;                // RunRecord::provenance, given by the daemon
  // Runs work off the event loop (a solve takes up to a second) and resumes on the loop when it is
  // done; given by the daemon. The work leaves its result where its captures point.
  std::function<boost::asio::awaitable<void>(std::function<void()>)> run_off_loop;
  // How long a pose waits for a lost device to come back before the run fails.
  std::chrono::milliseconds reconnect_wait{30000};
  int attempts_per_pose = 3;
  // The pause before a pose's next attempt (the drivers reconnect meanwhile).
  std::chrono::milliseconds retry_pause{500};
};

class CalibrationRun : public std::enable_shared_from_this<CalibrationRun> {
 public:
  using ProgressCallback = std::function<void(const nlohmann::json& progress)>;
  using FinishedCallback = std::function<void(const RunRecord& record)>;

  CalibrationRun(const boost::asio::any_io_executor& executor, RunSetup setup, devices::DeviceOwner::Lease lease,
                 const RunStore& store);

  void on_progress(ProgressCallback callback) { on_progress_ = std::move(callback); }
  void on_finished(FinishedCallback callback) { on_finished_ = std::move(callback); }

  // The whole run. Never throws: every outcome ends in run.json.
  boost::asio::awaitable<void> run();
  // Stops the robot and ends the run as cancelled at the next step; safe to call repeatedly.
  void cancel(const std::string& reason);

  bool finished() const { return finished_; }
  RunKind kind() const { return setup_.kind; }
  const RunRecord& record() const { return record_; }
  // After the run: a write of its X to the controller (calibration.apply), which the store has
  // appended to run.json; the loop's copy of the record says it too.
  void note_applied(const nlohmann::json& entry) {
    if (!record_.applied.is_array()) record_.applied = nlohmann::json::array();
    record_.applied.push_back(entry);
  }
  nlohmann::json progress() const { return progress_; }
  const std::string& id() const { return setup_.id; }

 private:
  struct PoseOutcome;
  boost::asio::awaitable<void> execute();
  boost::asio::awaitable<PoseOutcome> visit(const PlannedPose& pose);
  boost::asio::awaitable<void> wait_devices();
  boost::asio::awaitable<void> sleep(std::chrono::milliseconds duration);
  boost::asio::awaitable<void> maybe_replan(std::size_t next_index);
  // The poses recorded so far (a copy), solved off the loop.
  boost::asio::awaitable<std::shared_ptr<const calib::CalibrationResult>> solve_recorded(
      calib::CalibrationOptions options);
  // With calibration.target_sigma: solves the poses so far (from min_good_poses on) and says
  // whether the claimed 1-sigma meets the target.
  boost::asio::awaitable<bool> target_reached();
  // result.json's "run": poses used, planned and visited, the cell time, and the target's outcome.
  nlohmann::json run_figures(const calib::CalibrationResult& solved) const;
  boost::asio::awaitable<void> solve();
  boost::asio::awaitable<void> verify();
  void report(const std::string& stage, const std::string& message = {});
  void warn(const std::string& message);
  void log(const std::string& level, const std::string& message);
  boost::asio::awaitable<void> save_dataset();
  nlohmann::json dataset_json() const;  // the dataset with the run's provenance as its "meta"
  boost::asio::awaitable<void> write_off_loop(std::function<void()> write);
  // Decides the outcome; close_out() then writes it, releases the devices and tells the callbacks.
  void finish(RunState state, const std::string& reason);
  boost::asio::awaitable<void> close_out();
  void check_cancelled() const;
  // Unless the configuration lets a run resume motion after a reconnect, a robot link that was
  // lost since the run started ends it (failed, naming `what_failed` when there is one).
  void check_robot_link(const std::string& what_failed) const;

  boost::asio::any_io_executor executor_;
  RunSetup setup_;
  devices::DeviceOwner::Lease lease_;  // before the references into it
  devices::Sensor& sensor_;
  devices::Robot& robot_;
  RunFiles files_;
  RunRecord record_;
  calib::Dataset dataset_;  // the capture so far; dataset.json after every pose
  // A calibration's result.json once solved (ok or refused): the run's report.html is made of it.
  std::shared_ptr<const nlohmann::json> calibration_result_;
  std::vector<std::size_t> recorded_plan_index_;
  std::size_t current_ = 0;  // index into plan.poses of the pose in flight
  bool replanned_ = false;
  bool stopped_at_target_ = false;
  std::optional<std::chrono::steady_clock::time_point> last_capture_;  // the cell time ends here
  std::uint64_t robot_links_lost_at_start_ = 0;
  bool cancelled_ = false;
  std::string cancel_reason_;
  bool decided_ = false;   // finish() has set the outcome
  bool finished_ = false;  // close_out() has written it
  boost::asio::steady_timer sleeper_;
  std::chrono::steady_clock::time_point started_;
  std::chrono::steady_clock::duration pose_time_total_{};
  std::size_t poses_timed_ = 0;
  nlohmann::json progress_;
  ProgressCallback on_progress_;
  FinishedCallback on_finished_;
};

}  // namespace handeye
