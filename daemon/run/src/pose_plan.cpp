#include "handeye/run/pose_plan.h"
#include "handeye/common/angles.h"

#include "handeye/common/bounded_file.h"
#include "handeye/common/json_reader.h"

#include <fmt/format.h>
#include "handeye/gocator/sensor_geometry.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>

namespace handeye {
namespace {

namespace g2340 = gocator::g2340;

// The golden angle spreads the tilt axes: any few consecutive poses tilt about clearly
// non-parallel axes, and the whole plan covers every direction.
constexpr double kGoldenAngleDeg = 137.50776405003785;
// Tilts smaller than this hardly condition the rotation of X (tilts of 15-30 deg are what the
// calibration needs, docs/calibration.md section 5).
constexpr double kMinUsefulTiltDeg = 15.0;
// Room kept between the planned arc and the edges of the field of view and measurement range,
// for the error of the X the plan is placed with.
constexpr double kFovMarginMm = 6.0;
constexpr double kRangeMarginMm = 3.0;

// Radical inverse in base b: a low-discrepancy sequence in [0, 1) (van der Corput).
double radical_inverse(std::size_t k, unsigned base) {
  double inv = 1.0 / base, f = inv, r = 0.0;
  while (k > 0) {
    r += f * static_cast<double>(k % base);
    k /= base;
    f *= inv;
  }
  return r;
}

Eigen::Quaterniond to_eigen(const std::array<double, 4>& q) {
  return {q[0], q[1], q[2], q[3]};
}

std::array<double, 4> to_abb(Eigen::Quaterniond q) {
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;  // one of q, -q: the scalar part non-negative
  return {q.w(), q.x(), q.y(), q.z()};
}

std::string describe(const PlannedPose& pose) {
  return pose.label;
}

void validate(const PosePlanRequest& r) {
  const auto& c = r.calibration;
  if (!(c.sphere_radius_mm > 0)) throw PlanError("calibration.sphere_radius_mm must be positive");
  if (c.pose_count < 1) throw PlanError("calibration.pose_count must be at least 1");
  if (r.first_pose > static_cast<std::size_t>(c.pose_count)) {
    throw PlanError("re-plan from pose " + std::to_string(r.first_pose) + " but the plan has only " +
                    std::to_string(c.pose_count) + " poses");
  }
  const auto [lo, hi] = c.cut_offset_fraction;
  if (!(lo > 0.0 && hi < 1.0 && lo <= hi))
    throw PlanError("calibration.cut_offset_fraction: expected 0 < low <= high < 1");
  if (!(c.max_tilt_deg >= 0.0 && c.max_tilt_deg < 90.0)) throw PlanError("calibration.max_tilt_deg: expected [0, 90)");
  try {
    normalized(r.hand_eye, "the hand-eye to plan with");
  } catch (const InputError& e) {
    throw PlanError(e.what());
  }
  for (double v : r.sphere_center_base_mm) {
    if (!std::isfinite(v)) throw PlanError("sphere centre to plan around is not finite");
  }
}

// The design of pose k of a plan of n. Pose 0 is the reference: the sensor upright over the
// sphere, the line crossing it near its top. The first `coarse` poses (the first stage of a
// two-stage run, planned with the nominal X which may be a few mm off) keep the cut offset in
// the middle of its range so that an error of X cannot push the plane off the sphere or to
// d ~ 0; the rest sweep the whole range.
PoseDesign design_of(std::size_t k, const CalibrationConfig& c, double arc_x_limit_mm) {
  const auto [lo, hi] = c.cut_offset_fraction;
  const double mid = 0.5 * (lo + hi);
  const std::size_t coarse = static_cast<std::size_t>(std::max(c.two_stage ? c.coarse_pose_count : 0, 0));
  PoseDesign d;
  if (k == 0) {
    d.cut_offset_fraction = mid;
    return d;
  }
  const double tilt_min = std::min(kMinUsefulTiltDeg, c.max_tilt_deg);
  d.tilt_deg = tilt_min + (c.max_tilt_deg - tilt_min) * radical_inverse(k, 2);
  d.tilt_azimuth_deg = std::fmod(static_cast<double>(k) * kGoldenAngleDeg, 360.0);
  d.yaw_deg = c.yaw_span_deg * (radical_inverse(k, 3) - 0.5);
  const double sign = (k % 2 == 1) ? -1.0 : 1.0;
  double magnitude = mid;
  if (k >= coarse) {
    // Both ends of the range are visited early: 0, 1, 0.5, 0.25, 0.75, ...
    const std::size_t j = k - coarse;
    const double u = j == 0 ? 0.0 : (j == 1 ? 1.0 : radical_inverse(j - 1, 2));
    magnitude = lo + (hi - lo) * u;
  }
  d.cut_offset_fraction = sign * magnitude;
  d.arc_x_mm = arc_x_limit_mm * (2.0 * radical_inverse(k, 5) - 1.0);
  return d;
}

// Sensor orientation of the reference pose in the base frame: z up (the sensor looks straight
// down) and the laser line along the horizontal direction the bracket gives it when the flange
// points down, so the wrist stays near its usual configuration.
Eigen::Matrix3d reference_sensor_orientation(const Eigen::Quaterniond& hand_eye_rotation) {
  const Eigen::Quaterniond flange_down(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitY()));
  const Eigen::Vector3d natural_x = (flange_down * hand_eye_rotation) * Eigen::Vector3d::UnitX();
  Eigen::Vector3d x(natural_x.x(), natural_x.y(), 0.0);
  if (x.norm() < 0.1) x = Eigen::Vector3d::UnitX();  // line near vertical when flange points down
  x.normalize();
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  Eigen::Matrix3d m;
  m.col(0) = x;
  m.col(1) = z.cross(x);
  m.col(2) = z;
  return m;
}

std::string label_of(std::size_t k, const PoseDesign& d) {
  if (k == 0) return "reference (" + fmt::format("d {:+.2f}R", d.cut_offset_fraction) + ")";
  return "pose " + std::to_string(k) + ": " +
         fmt::format("tilt {:.1f} deg az {:.0f} deg, yaw {:+.0f} deg, d {:+.2f}R, x {:+.0f} mm", d.tilt_deg,
                     d.tilt_azimuth_deg, d.yaw_deg, d.cut_offset_fraction, d.arc_x_mm);
}

const char* axis_name(int i) {
  return i == 0 ? "x" : (i == 1 ? "y" : "z");
}

}  // namespace

PosePlanRequest nominal_plan_request(const CalibrationConfig& calibration, const RobotConfig& robot) {
  PosePlanRequest r;
  r.calibration = calibration;
  r.workspace = robot.workspace;
  r.hand_eye = calibration.nominal_hand_eye;
  r.sphere_center_base_mm = calibration.sphere_center_base_mm;
  r.source = "generated from the nominal hand-eye";
  return r;
}

PlannedPose place_pose(const PosePlanRequest& request, std::size_t index, const PoseDesign& d) {
  const double zc = g2340::kStandoffCentreMm - request.calibration.standoff_mm;  // sphere centre's sensor z
  const Eigen::Quaterniond q_x = to_eigen(request.hand_eye.quaternion).normalized();
  const Eigen::Vector3d t_x(request.hand_eye.position_mm.data());
  const Eigen::Vector3d centre(request.sphere_center_base_mm.data());
  const Eigen::Matrix3d reference = reference_sensor_orientation(q_x);
  const Eigen::Vector3d tilt_axis(std::cos(radians(d.tilt_azimuth_deg)), std::sin(radians(d.tilt_azimuth_deg)), 0.0);
  const Eigen::Matrix3d r_sensor = Eigen::AngleAxisd(radians(d.yaw_deg), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                                   reference * Eigen::AngleAxisd(radians(d.tilt_deg), tilt_axis).toRotationMatrix();
  const Eigen::Vector3d p_sensor(d.arc_x_mm, d.cut_offset_fraction * request.calibration.sphere_radius_mm, zc);
  // sensor in base S = B X, so B = S X^-1.
  const Eigen::Vector3d t_sensor = centre - r_sensor * p_sensor;
  const Eigen::Matrix3d r_flange = r_sensor * q_x.toRotationMatrix().transpose();
  const Eigen::Vector3d t_flange = t_sensor - r_flange * t_x;

  PlannedPose pose;
  pose.index = index;
  pose.label = label_of(index, d);
  pose.flange.position_mm = {t_flange.x(), t_flange.y(), t_flange.z()};
  pose.flange.quaternion = to_abb(Eigen::Quaterniond(r_flange));
  pose.design = d;
  pose.sphere_center_sensor_mm = std::array<double, 3>{p_sensor.x(), p_sensor.y(), p_sensor.z()};
  return pose;
}

double arc_x_limit_mm(const CalibrationConfig& c) {
  const double radius = c.sphere_radius_mm;
  const double zc = g2340::kStandoffCentreMm - c.standoff_mm;  // sphere centre's sensor z
  // Every design must keep the arc inside the measurement area: the top of the largest circle
  // (r -> R at small d) below the near end, the centre level above the far end, and the circle
  // inside the fan at the height of its top, where the fan is narrowest.
  if (zc + radius > g2340::kZNearMm - kRangeMarginMm || zc < g2340::kZFarMm + kRangeMarginMm) {
    throw PlanError("calibration.standoff_mm " + fmt::format("{:.1f}", c.standoff_mm) +
                    " puts the sphere outside the Gocator 2340's measurement range (" +
                    fmt::format("{:.0f}-{:.0f} mm from the sensor, sphere radius {:.1f} mm)", g2340::kClearanceMm,
                                g2340::kFarDistanceMm, radius));
  }
  const double arc_x_limit = g2340::fov_half_width_at(zc + radius) - radius - kFovMarginMm;
  if (arc_x_limit < 0) {
    throw PlanError("the sphere (radius " + fmt::format("{:.1f}", radius) +
                    " mm) does not fit the field of view at standoff " + fmt::format("{:.1f} mm", c.standoff_mm));
  }

  return arc_x_limit;
}

PosePlan plan_calibration_poses(const PosePlanRequest& request) {
  validate(request);
  const auto& c = request.calibration;
  const double arc_x_limit = arc_x_limit_mm(c);

  PosePlan plan;
  plan.source = request.source;
  for (std::size_t k = request.first_pose; k < static_cast<std::size_t>(c.pose_count); ++k) {
    PlannedPose pose = place_pose(request, k, design_of(k, c, 0.8 * arc_x_limit));
    plan.poses.push_back(std::move(pose));
  }
  check_plan_in_workspace(plan, request.workspace);
  return plan;
}

PosePlan make_pose_plan(const CalibrationConfig& calibration, const RobotConfig& robot) {
  if (!calibration.plan_file.empty()) return load_pose_plan_file(calibration.plan_file, robot.workspace);
  return plan_calibration_poses(nominal_plan_request(calibration, robot));
}

PosePlan replan_with_coarse_hand_eye(const CalibrationConfig& calibration, const RobotConfig& robot,
                                     const Pose& coarse_hand_eye,
                                     const std::array<double, 3>& coarse_sphere_center_base_mm,
                                     std::size_t first_pose) {
  PosePlanRequest r = nominal_plan_request(calibration, robot);
  r.hand_eye = coarse_hand_eye;
  r.sphere_center_base_mm = coarse_sphere_center_base_mm;
  r.first_pose = first_pose;
  r.source = "generated from the coarse hand-eye of the first " + std::to_string(first_pose) + " poses";
  return plan_calibration_poses(r);
}

PosePlan replace_designs_with_coarse_hand_eye(const CalibrationConfig& calibration, const RobotConfig& robot,
                                              const Pose& coarse_hand_eye,
                                              const std::array<double, 3>& coarse_sphere_center_base_mm,
                                              const std::vector<PlannedPose>& poses) {
  PosePlanRequest r = nominal_plan_request(calibration, robot);
  r.hand_eye = coarse_hand_eye;
  r.sphere_center_base_mm = coarse_sphere_center_base_mm;
  validate(r);
  PosePlan plan;
  plan.source = "their designs placed with the coarse hand-eye";
  for (const auto& pose : poses) {
    if (!pose.design) throw PlanError("pose " + std::to_string(pose.index) + " has no design to place", pose.index);
    PlannedPose placed = place_pose(r, pose.index, *pose.design);
    placed.label = pose.label;
    plan.poses.push_back(std::move(placed));
  }
  check_plan_in_workspace(plan, r.workspace);
  return plan;
}

void check_plan_in_workspace(const PosePlan& plan, const WorkspaceConfig& workspace) {
  for (const auto& pose : plan.poses) {
    for (int i = 0; i < 3; ++i) {
      const double v = pose.flange.position_mm[i];
      const bool below = !(v >= workspace.min[i]);  // NaN counts as outside
      const bool above = !(v <= workspace.max[i]);
      if (!below && !above) continue;
      const auto& p = pose.flange.position_mm;
      throw PlanError("pose " + std::to_string(pose.index) + " (" + describe(pose) + "): flange position " +
                          fmt::format("[{:.1f}, {:.1f}, {:.1f}] mm", p[0], p[1], p[2]) +
                          " leaves the workspace: " + axis_name(i) +
                          (below ? fmt::format(" {:.1f} < min {:.1f}", v, workspace.min[i])
                                 : fmt::format(" {:.1f} > max {:.1f}", v, workspace.max[i])) +
                          " (robot.workspace)",
                      pose.index);
    }
  }
}

PosePlan parse_pose_plan(const nlohmann::json& json, const std::string& source) {
  if (!json.is_object()) throw JsonError("", "expected an object with \"poses\", got " + json_type_name(json));
  for (const auto& item : json.items()) {
    if (item.key() != "poses" && item.key() != "source") throw JsonError(item.key(), "unknown key");
  }
  const auto it = json.find("poses");
  if (it == json.end()) throw JsonError("poses", "missing");
  if (!it->is_array()) throw JsonError("poses", "expected an array, got " + json_type_name(*it));
  if (it->empty()) throw JsonError("poses", "expected at least one pose");
  if (it->size() > kMaxPlanPoses) {
    throw JsonError("poses",
                    std::to_string(it->size()) + " poses: a plan has at most " + std::to_string(kMaxPlanPoses));
  }

  PosePlan plan;
  plan.source = source;
  for (std::size_t i = 0; i < it->size(); ++i) {
    const std::string path = "poses[" + std::to_string(i) + "]";
    JsonObjectReader r((*it)[i], path);
    PlannedPose pose;
    int index = static_cast<int>(i);
    r.read("index", index, 0);
    if (!plan.poses.empty() && static_cast<std::size_t>(index) <= plan.poses.back().index) {
      throw JsonError(r.path_of("index"), "expected indices to increase from pose to pose");
    }
    pose.index = static_cast<std::size_t>(index);
    pose.label = "pose " + std::to_string(pose.index);
    r.read("label", pose.label);
    if (!r.has("flange")) throw JsonError(r.path_of("flange"), "missing");
    {
      auto f = r.object("flange");
      read_pose_fields(f, pose.flange);
      f.finish();
    }
    if (r.has("design")) {
      auto d = r.object("design");
      PoseDesign design;
      d.read("tilt_deg", design.tilt_deg, 0.0, 90.0);
      d.read("tilt_azimuth_deg", design.tilt_azimuth_deg, -360.0, 360.0);
      d.read("yaw_deg", design.yaw_deg, -360.0, 360.0);
      d.read("cut_offset_fraction", design.cut_offset_fraction, -1.0, 1.0);
      d.read("arc_x_mm", design.arc_x_mm);
      d.finish();
      pose.design = design;
    }
    if (r.has("sphere_center_sensor_mm")) {
      std::array<double, 3> p{};
      r.read("sphere_center_sensor_mm", p);
      pose.sphere_center_sensor_mm = p;
    }
    r.finish();
    plan.poses.push_back(std::move(pose));
  }
  return plan;
}

PosePlan load_pose_plan_file(const std::filesystem::path& file, const WorkspaceConfig& workspace) {
  PosePlan plan = parse_json_file(
      file, "pose plan file", [&](const nlohmann::json& json) { return parse_pose_plan(json, file.string()); },
      kMaxPlanBytes);
  try {
    check_plan_in_workspace(plan, workspace);
  } catch (const PlanError& e) {
    throw PlanError(file.string() + ": " + e.what(), e.pose_index());
  }
  return plan;
}

std::string plan_name_rule(const CalibrationConfig& calibration) {
  if (calibration.plan_dir.empty()) {
    return "refused: no calibration.plan_dir is configured, so no plan can be named; send the plan inline as "
           "params.plan";
  }
  return "refused: a plan is named by the plain file name (no '/', not '..') of a regular file of at most " +
         std::to_string(kMaxPlanBytes) + " bytes in calibration.plan_dir";
}

PosePlan load_plan_from_dir(const CalibrationConfig& calibration, const std::string& name,
                            const WorkspaceConfig& workspace, const std::string& field) {
  const std::string text =
      read_client_file(calibration.plan_dir, name, kMaxPlanBytes, field, plan_name_rule(calibration));
  PosePlan plan;
  try {
    plan = parse_pose_plan(parse_json_text(text, ""), "plan " + name + " of calibration.plan_dir");
  } catch (const JsonError& e) {
    throw JsonError(field, e.what());
  }
  check_plan_in_workspace(plan, workspace);
  return plan;
}

nlohmann::json to_json(const PosePlan& plan) {
  nlohmann::json poses = nlohmann::json::array();
  for (const auto& p : plan.poses) {
    nlohmann::json j = {{"index", p.index},
                        {"label", p.label},
                        {"flange", {{"position_mm", p.flange.position_mm}, {"quaternion", p.flange.quaternion}}}};
    if (p.design) {
      j["design"] = {{"tilt_deg", p.design->tilt_deg},
                     {"tilt_azimuth_deg", p.design->tilt_azimuth_deg},
                     {"yaw_deg", p.design->yaw_deg},
                     {"cut_offset_fraction", p.design->cut_offset_fraction},
                     {"arc_x_mm", p.design->arc_x_mm}};
    }
    if (p.sphere_center_sensor_mm) j["sphere_center_sensor_mm"] = *p.sphere_center_sensor_mm;
    poses.push_back(std::move(j));
  }
  return {{"source", plan.source}, {"poses", std::move(poses)}};
}

}  // namespace handeye
