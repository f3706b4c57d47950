#pragma once
// The calibration pose plan: where the flange goes so that the laser line cuts the sphere at
// well-spread poses: tilts about two non-parallel axes, varied yaw, cut offsets d of both signs
// over about 0.3R-0.8R, the arc at different x across the field of view (docs/calibration.md
// says what each condition of X needs).
//
// A generated plan is a pure function of the configuration and of the hand-eye X and sphere centre
// it plans with: the nominal ones from the config, or, in a two-stage run, the coarse estimate
// after the first poses (replan_with_coarse_hand_eye keeps each pose's design and re-places it).
// Every pose of a plan is checked against the robot workspace; a pose that leaves it is an error
// naming the pose. A plan can also be read from a JSON file (the format to_json writes):
//
//   { "poses": [ { "label": "reference",
//                  "flange": { "position_mm": [x, y, z], "quaternion": [q1, q2, q3, q4] } }, ... ] }
//
// Quaternions are ABB order (q1 scalar), flange = tool0 in the base frame, as everywhere.
#include "handeye/common/errors.h"
#include "handeye/io/config.h"

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace handeye {

// A plan that cannot be made or used: a pose outside the workspace, a design the sensor's
// measurement area cannot hold, bad planner inputs. pose_index names the pose when there is one.
class PlanError : public Error {
 public:
  PlanError(const std::string& what, std::optional<std::size_t> pose_index = std::nullopt)
      : Error(ErrorKind::plan, what), pose_index_(pose_index) {}
  const std::optional<std::size_t>& pose_index() const noexcept { return pose_index_; }

 private:
  std::optional<std::size_t> pose_index_;
};

// What one pose is meant to show, in the sensor frame of the hand-eye it was planned with.
struct PoseDesign {
  double tilt_deg = 0.0;             // tilt of the sensor's z axis away from the vertical
  double tilt_azimuth_deg = 0.0;     // direction of the tilt axis in the reference sensor frame
  double yaw_deg = 0.0;              // rotation about the base z axis from the reference
  double cut_offset_fraction = 0.0;  // signed d / R: the sphere centre's sensor y is this * R
  double arc_x_mm = 0.0;             // sensor x of the sphere centre (where the arc lies on the line)
};

struct PlannedPose {
  std::size_t index = 0;             // position in the full plan (also after a re-plan of its tail)
  std::string label;                 // "reference", "pose 7: tilt 22.5 deg az 137 deg, yaw -30 deg, d -0.55R, x +18 mm"
  Pose flange;                       // tool0 in base, ABB quaternion order, normalised
  std::optional<PoseDesign> design;  // absent for a plan read from a file
  std::optional<std::array<double, 3>> sphere_center_sensor_mm;  // expected centre, planning X
};

struct PosePlan {
  std::vector<PlannedPose> poses;
  std::string source;  // "generated from the nominal hand-eye", "... coarse hand-eye", or the file
};

// Inputs of a generated plan. first_pose > 0 plans only the tail [first_pose, pose_count).
struct PosePlanRequest {
  CalibrationConfig calibration;
  WorkspaceConfig workspace;
  Pose hand_eye;                                // flange <- sensor to plan with
  std::array<double, 3> sphere_center_base_mm;  // sphere centre to plan around
  std::size_t first_pose = 0;
  std::string source = "generated";
};

// The request for the nominal plan: calibration.nominal_hand_eye and calibration.sphere_center_base_mm.
PosePlanRequest nominal_plan_request(const CalibrationConfig& calibration, const RobotConfig& robot);

// One pose of a design, placed with the request's hand-eye, sphere and standoff (its label says the
// design; the workspace is not checked).
PlannedPose place_pose(const PosePlanRequest& request, std::size_t index, const PoseDesign& design);

// The largest |arc_x_mm| a design may have: the arc inside the field of view with the planner's
// margin. Throws PlanError when the sphere does not fit the measurement area at the standoff.
double arc_x_limit_mm(const CalibrationConfig& calibration);

// Throws PlanError (bad inputs, a design outside the measurement area, a pose outside the workspace).
PosePlan plan_calibration_poses(const PosePlanRequest& request);

// The nominal plan of a configuration: from calibration.plan_file when set (read and checked
// against the workspace: file I/O, keep it off the event loop), generated otherwise. Throws
// PlanError or JsonError.
PosePlan make_pose_plan(const CalibrationConfig& calibration, const RobotConfig& robot);

// Two-stage run: poses [first_pose, pose_count) of the same designs, placed with the coarse
// hand-eye and sphere centre estimated from the first stage. Throws PlanError.
PosePlan replan_with_coarse_hand_eye(const CalibrationConfig& calibration, const RobotConfig& robot,
                                     const Pose& coarse_hand_eye,
                                     const std::array<double, 3>& coarse_sphere_center_base_mm, std::size_t first_pose);

// Two-stage run of a plan whose poses carry their designs (a chosen plan, a plan file written by
// `handeye plan -o`): the same designs placed with the coarse hand-eye and sphere centre, each
// pose keeping its index. Throws PlanError (a pose without a design, one outside the workspace).
PosePlan replace_designs_with_coarse_hand_eye(const CalibrationConfig& calibration, const RobotConfig& robot,
                                              const Pose& coarse_hand_eye,
                                              const std::array<double, 3>& coarse_sphere_center_base_mm,
                                              const std::vector<PlannedPose>& poses);

// Throws PlanError naming the first pose whose flange position leaves the workspace box.
void check_plan_in_workspace(const PosePlan& plan, const WorkspaceConfig& workspace);

// The most poses a plan may have: what pose_count allows a generated one.
inline constexpr std::size_t kMaxPlanPoses = 1000;

// The plan file format above. Throws JsonError naming the pose and field (quaternion norm off by
// more than 1e-3 refused; nearer, normalised), or "poses" when there are more than kMaxPlanPoses.
// Does not check the workspace.
PosePlan parse_pose_plan(const nlohmann::json& json, const std::string& source);
// Reads (a regular file of at most kMaxPlanBytes), parses and checks against the workspace. For
// files the reader may read anyway: the operator's calibration.plan_file, the CLI's --plan. Throws
// JsonError (prefixed by the file name; syntax errors give line and column only) or PlanError.
PosePlan load_pose_plan_file(const std::filesystem::path& file, const WorkspaceConfig& workspace);

// The refusal of a plan a client names by `field`: the same words whatever was wrong, so that
// they tell nothing about what the name points at.
std::string plan_name_rule(const CalibrationConfig& calibration);

// The plan a client names as `name` in calibration.plan_dir (bounded_file.h: a plain name, a
// regular file of at most kMaxPlanBytes, no symlink out of the directory). Throws
// ClientFileRefused(field, plan_name_rule), JsonError at `field` (syntax: line and column only;
// otherwise the plan's key path and rule, as for an inline plan) or PlanError.
PosePlan load_plan_from_dir(const CalibrationConfig& calibration, const std::string& name,
                            const WorkspaceConfig& workspace, const std::string& field);

// The plan as the file format above, with each pose's design when it has one.
nlohmann::json to_json(const PosePlan& plan);

}  // namespace handeye
