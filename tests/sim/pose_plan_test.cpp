// The calibration pose planner: the plan's geometry against what docs/calibration.md asks for,
// the workspace check, re-planning with a coarse X, and plan files. The renderer checks that
// each planned pose really shows the sphere.
#include "handeye/run/pose_plan.h"
#include "handeye/common/json_reader.h"
#include "handeye/gocator/sensor_geometry.h"
#include "handeye/io/config.h"
#include "handeye/sensor_model/profile_renderer.h"
#include "sim_cell_config.h"
#include "sim_test_support.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <fstream>

namespace handeye {
namespace {

using sim_cell_testing::iso;
using sim_cell_testing::sim_config;

namespace g2340 = gocator::g2340;
using ::testing::HasSubstr;

double abb_distance(const PlannedPose& a, const PlannedPose& b) {
  return (Eigen::Vector3d(a.flange.position_mm.data()) - Eigen::Vector3d(b.flange.position_mm.data())).norm();
}

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() / ("handeye-plan-test-" + std::to_string(::getpid()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::filesystem::path write(const std::string& name, const std::string& text) const {
    std::ofstream(path_ / name) << text;
    return path_ / name;
  }

 private:
  std::filesystem::path path_;
};

TEST(PosePlan, NominalPlanHasEveryPoseInsideTheWorkspaceWithUnitQuaternions) {
  const Config c = sim_config();
  const PosePlan plan = make_pose_plan(c.calibration, c.robot);
  ASSERT_EQ(plan.poses.size(), static_cast<std::size_t>(c.calibration.pose_count));
  for (std::size_t k = 0; k < plan.poses.size(); ++k) {
    const auto& p = plan.poses[k];
    EXPECT_EQ(p.index, k);
    const auto& q = p.flange.quaternion;
    EXPECT_NEAR(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3], 1.0, 1e-12);
    for (int i = 0; i < 3; ++i) {
      EXPECT_GE(p.flange.position_mm[i], c.robot.workspace.min[i]);
      EXPECT_LE(p.flange.position_mm[i], c.robot.workspace.max[i]);
    }
    ASSERT_TRUE(p.design.has_value());
    ASSERT_TRUE(p.sphere_center_sensor_mm.has_value());
  }
  EXPECT_THAT(plan.poses[0].label, HasSubstr("reference"));
}

TEST(PosePlan, SphereSitsWhereTheDesignSaysInsideTheMeasurementArea) {
  const Config c = sim_config();
  const auto& cal = c.calibration;
  const PosePlan plan = make_pose_plan(cal, c.robot);
  const Eigen::Isometry3d x = iso(cal.nominal_hand_eye);
  const Eigen::Vector3d centre(cal.sphere_center_base_mm.data());
  const double radius = cal.sphere_radius_mm;
  bool positive = false, negative = false;
  double x_min = 1e9, x_max = -1e9;
  for (const auto& pose : plan.poses) {
    SCOPED_TRACE(pose.label);
    const Eigen::Vector3d p = (iso(pose.flange) * x).inverse() * centre;
    const auto& expected = *pose.sphere_center_sensor_mm;
    EXPECT_NEAR(p.x(), expected[0], 1e-9);
    EXPECT_NEAR(p.y(), expected[1], 1e-9);
    EXPECT_NEAR(p.z(), expected[2], 1e-9);
    EXPECT_NEAR(p.z(), g2340::kStandoffCentreMm - cal.standoff_mm, 1e-9);
    const double d = std::abs(p.y()) / radius;
    EXPECT_GE(d, cal.cut_offset_fraction[0] - 1e-12);
    EXPECT_LE(d, cal.cut_offset_fraction[1] + 1e-12);
    (p.y() > 0 ? positive : negative) = true;
    const double r = std::sqrt(radius * radius - p.y() * p.y());
    EXPECT_LE(std::abs(p.x()) + r, g2340::fov_half_width_at(p.z() + r));
    EXPECT_LE(p.z() + r, g2340::kZNearMm);
    x_min = std::min(x_min, p.x());
    x_max = std::max(x_max, p.x());
  }
  EXPECT_TRUE(positive && negative) << "cut offsets of both signs";
  EXPECT_LT(x_min, -20.0) << "arc placed across the field of view";
  EXPECT_GT(x_max, 20.0);
}

TEST(PosePlan, CutOffsetsSpanTheConfiguredRangeAfterTheFirstStage) {
  const Config c = sim_config();
  const auto& cal = c.calibration;
  const PosePlan plan = make_pose_plan(cal, c.robot);
  double lo = 1.0, hi = 0.0;
  for (const auto& pose : plan.poses) {
    const double d = std::abs(pose.design->cut_offset_fraction);
    if (pose.index < static_cast<std::size_t>(cal.coarse_pose_count)) {
      // Planned with the nominal X, a few mm off: kept mid-range so an error cannot lose the sphere.
      EXPECT_NEAR(d, 0.5 * (cal.cut_offset_fraction[0] + cal.cut_offset_fraction[1]), 1e-12);
    }
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  EXPECT_NEAR(lo, cal.cut_offset_fraction[0], 1e-12);
  EXPECT_NEAR(hi, cal.cut_offset_fraction[1], 1e-12);
}

TEST(PosePlan, TiltsAboutNonParallelAxesAndVariedYaw) {
  const Config c = sim_config();
  const auto& cal = c.calibration;
  const PosePlan plan = make_pose_plan(cal, c.robot);
  const Eigen::Isometry3d x = iso(cal.nominal_hand_eye);
  const Eigen::Matrix3d reference = (iso(plan.poses[0].flange) * x).linear();
  std::vector<Eigen::Vector3d> axes;
  double yaw_min = 1e9, yaw_max = -1e9;
  for (std::size_t k = 1; k < plan.poses.size(); ++k) {
    const auto& pose = plan.poses[k];
    const Eigen::Matrix3d sensor = (iso(pose.flange) * x).linear();
    // Tilt: the angle between the sensor's viewing axis and the vertical.
    const double tilt = std::acos(std::clamp(sensor.col(2).dot(Eigen::Vector3d::UnitZ()), -1.0, 1.0)) * 180 / M_PI;
    EXPECT_GE(tilt, 15.0 - 1e-9) << pose.label;
    EXPECT_LE(tilt, cal.max_tilt_deg + 1e-9) << pose.label;
    EXPECT_NEAR(tilt, pose.design->tilt_deg, 1e-9);
    const Eigen::AngleAxisd relative(reference.transpose() * sensor);
    axes.push_back(relative.axis());
    yaw_min = std::min(yaw_min, pose.design->yaw_deg);
    yaw_max = std::max(yaw_max, pose.design->yaw_deg);
  }
  // Within the first stage alone there are rotation axes far from parallel.
  double widest = 0.0;
  for (std::size_t a = 0; a + 1 < static_cast<std::size_t>(cal.coarse_pose_count); ++a) {
    for (std::size_t b = a + 1; b + 1 < static_cast<std::size_t>(cal.coarse_pose_count); ++b) {
      widest = std::max(widest, std::acos(std::min(1.0, std::abs(axes[a].dot(axes[b])))) * 180 / M_PI);
    }
  }
  EXPECT_GT(widest, 60.0);
  EXPECT_GT(yaw_max - yaw_min, 0.7 * cal.yaw_span_deg);
}

TEST(PosePlan, IsDeterministic) {
  const Config c = sim_config();
  EXPECT_EQ(to_json(make_pose_plan(c.calibration, c.robot)), to_json(make_pose_plan(c.calibration, c.robot)));
}

TEST(PosePlan, EveryPlannedPoseShowsTheSphereInARenderedProfile) {
  // The scene's TRUE X is off from the nominal one the plan uses by a few mm and degrees: the
  // first-stage poses must still cut the sphere with a usable arc.
  const Config c = sim_config();
  sensor_model::Scene scene;
  scene.noise.enabled = false;
  const PosePlan plan = make_pose_plan(c.calibration, c.robot);
  for (const auto& pose : plan.poses) {
    const sensor_model::SimProfile p = sensor_model::render_profile(scene, iso(pose.flange), nullptr);
    std::size_t sphere = 0;
    for (auto s : p.surface) sphere += s == sensor_model::Surface::kSphere;
    // A chord of at least about 6 mm of arc.
    EXPECT_GT(static_cast<double>(sphere) * p.x_step_mm, 6.0) << pose.label;
  }
}

TEST(PosePlan, ReplanWithCoarseHandEyeKeepsTheDesignsAndCentresTheTrueSphere) {
  const Config c = sim_config();
  const auto& cal = c.calibration;
  const PosePlan nominal = make_pose_plan(cal, c.robot);
  const sensor_model::Scene scene;
  const Pose truth{scene.true_hand_eye.position_mm, scene.true_hand_eye.quaternion};
  const std::size_t first = static_cast<std::size_t>(cal.coarse_pose_count);
  const PosePlan tail = replan_with_coarse_hand_eye(cal, c.robot, truth, scene.sphere.center_base_mm, first);
  ASSERT_EQ(tail.poses.size(), nominal.poses.size() - first);
  EXPECT_THAT(tail.source, HasSubstr("coarse"));
  const Eigen::Vector3d centre(scene.sphere.center_base_mm.data());
  for (std::size_t k = 0; k < tail.poses.size(); ++k) {
    const auto& p = tail.poses[k];
    const auto& n = nominal.poses[first + k];
    EXPECT_EQ(p.index, first + k);
    EXPECT_EQ(p.label, n.label);
    EXPECT_DOUBLE_EQ(p.design->cut_offset_fraction, n.design->cut_offset_fraction);
    EXPECT_GT(abb_distance(p, n), 0.5) << "placed differently with a different X";
    // With the true X and centre, the true sphere is exactly where the design puts it.
    const Eigen::Vector3d s = (iso(p.flange) * sensor_model::to_isometry(scene.true_hand_eye)).inverse() * centre;
    EXPECT_NEAR(s.y(), n.design->cut_offset_fraction * cal.sphere_radius_mm, 1e-9);
    EXPECT_NEAR(s.x(), n.design->arc_x_mm, 1e-9);
  }
}

TEST(PosePlan, ReplanWithTheNominalHandEyeIsTheNominalTail) {
  const Config c = sim_config();
  const auto& cal = c.calibration;
  const PosePlan nominal = make_pose_plan(cal, c.robot);
  const PosePlan tail = replan_with_coarse_hand_eye(cal, c.robot, cal.nominal_hand_eye, cal.sphere_center_base_mm, 6);
  ASSERT_EQ(tail.poses.size(), nominal.poses.size() - 6);
  for (std::size_t k = 0; k < tail.poses.size(); ++k) {
    for (int i = 0; i < 3; ++i)
      EXPECT_DOUBLE_EQ(tail.poses[k].flange.position_mm[i], nominal.poses[k + 6].flange.position_mm[i]);
  }
  EXPECT_THROW(replan_with_coarse_hand_eye(cal, c.robot, cal.nominal_hand_eye, cal.sphere_center_base_mm, 16),
               PlanError);
}

TEST(PosePlan, PoseOutsideTheWorkspaceIsAnErrorNamingThePose) {
  Config c = sim_config();
  c.robot.workspace.max[0] = 420.0;  // the plan reaches x = 475 mm
  try {
    make_pose_plan(c.calibration, c.robot);
    FAIL() << "expected PlanError";
  } catch (const PlanError& e) {
    ASSERT_TRUE(e.pose_index().has_value());
    EXPECT_THAT(e.what(), HasSubstr("pose " + std::to_string(*e.pose_index())));
    EXPECT_THAT(e.what(), HasSubstr("leaves the workspace: x"));
    EXPECT_THAT(e.what(), HasSubstr("> max 420.0"));
  }
}

TEST(PosePlan, StandoffOutsideTheRangeIsRefused) {
  Config c = sim_config();
  c.calibration.standoff_mm = 180.0;  // nearer than the clearance
  EXPECT_THROW(
      {
        try {
          make_pose_plan(c.calibration, c.robot);
        } catch (const PlanError& e) {
          EXPECT_THAT(e.what(), HasSubstr("standoff_mm"));
          throw;
        }
      },
      PlanError);
  c.calibration.standoff_mm = 405.0;
  EXPECT_THROW(make_pose_plan(c.calibration, c.robot), PlanError);
}

TEST(PosePlan, NonUnitHandEyeQuaternionIsRefused) {
  Config c = sim_config();
  PosePlanRequest r = nominal_plan_request(c.calibration, c.robot);
  r.hand_eye.quaternion = {0.0, 0.0, 0.0, 0.0};
  EXPECT_THROW(plan_calibration_poses(r), PlanError);
}

TEST(PosePlanFile, RoundTripsThroughJson) {
  const Config c = sim_config();
  const PosePlan plan = make_pose_plan(c.calibration, c.robot);
  TempDir dir;
  const auto file = dir.write("plan.json", to_json(plan).dump(2));
  const PosePlan back = load_pose_plan_file(file, c.robot.workspace);
  ASSERT_EQ(back.poses.size(), plan.poses.size());
  EXPECT_EQ(back.source, file.string());
  for (std::size_t k = 0; k < plan.poses.size(); ++k) {
    EXPECT_EQ(back.poses[k].label, plan.poses[k].label);
    EXPECT_EQ(back.poses[k].index, plan.poses[k].index);
    for (int i = 0; i < 3; ++i)
      EXPECT_DOUBLE_EQ(back.poses[k].flange.position_mm[i], plan.poses[k].flange.position_mm[i]);
    for (int i = 0; i < 4; ++i)
      EXPECT_NEAR(back.poses[k].flange.quaternion[i], plan.poses[k].flange.quaternion[i], 1e-15);
    ASSERT_TRUE(back.poses[k].design.has_value());
    EXPECT_DOUBLE_EQ(back.poses[k].design->yaw_deg, plan.poses[k].design->yaw_deg);
  }
}

TEST(PosePlanFile, ConfigPlanFileIsUsedInsteadOfTheGeneratedPlan) {
  Config c = sim_config();
  TempDir dir;
  const auto file = dir.write("plan.json", R"({"poses": [
      {"flange": {"position_mm": [400, 0, 430], "quaternion": [0, 0, 1, 0]}},
      {"label": "second", "flange": {"position_mm": [380, 10, 420], "quaternion": [0, 0, 1.0004, 0]}}]})");
  c.calibration.plan_file = file.string();
  const PosePlan plan = make_pose_plan(c.calibration, c.robot);
  ASSERT_EQ(plan.poses.size(), 2u);
  EXPECT_EQ(plan.poses[0].label, "pose 0");
  EXPECT_EQ(plan.poses[1].label, "second");
  EXPECT_DOUBLE_EQ(plan.poses[1].flange.quaternion[2], 1.0);  // normalised
  EXPECT_FALSE(plan.poses[0].design.has_value());
}

std::string plan_file_error(const std::string& text) {
  TempDir dir;
  const auto file = dir.write("bad.json", text);
  try {
    load_pose_plan_file(file, WorkspaceConfig{});
  } catch (const std::exception& e) {
    const std::string what = e.what();
    EXPECT_THAT(what, HasSubstr(file.string()));
    return what.substr(file.string().size());
  }
  return "no error";
}

TEST(PosePlanFile, BadFilesAreRefusedNamingThePoseAndField) {
  EXPECT_THAT(plan_file_error("{"), HasSubstr("not valid JSON"));
  EXPECT_THAT(plan_file_error("[]"), HasSubstr("expected an object"));
  EXPECT_THAT(plan_file_error("{}"), HasSubstr("poses: missing"));
  EXPECT_THAT(plan_file_error(R"({"poses": []})"), HasSubstr("poses: expected at least one pose"));
  EXPECT_THAT(plan_file_error(R"({"poses": [], "pose": 1})"), HasSubstr("pose: unknown key"));
  EXPECT_THAT(plan_file_error(R"({"poses": [{"flange": {"position_mm": [400, 0, 430], "quaternion": [0, 0, 1, 0]}},
                                            {"flange": {"position_mm": [400, 0, 430], "quaternion": [0, 0, 1.1, 0]}}]})"),
              HasSubstr("poses[1].flange.quaternion: expected a unit quaternion"));
  EXPECT_THAT(
      plan_file_error(R"({"poses": [{"flange": {"position_mm": [400, "0", 430], "quaternion": [0, 0, 1, 0]}}]})"),
      HasSubstr("poses[0].flange.position_mm"));
  EXPECT_THAT(plan_file_error(R"({"poses": [{"flange": {"quaternion": [0, 0, 1, 0]}}]})"),
              HasSubstr("poses[0].flange.position_mm: missing"));
  EXPECT_THAT(plan_file_error(
                  R"({"poses": [{"flange": {"position_mm": [400, 0, 430], "quaternion": [0, 0, 1, 0]}, "speed": 3}]})"),
              HasSubstr("poses[0].speed"));
  EXPECT_THAT(
      plan_file_error(R"({"poses": [{"index": 3, "flange": {"position_mm": [400, 0, 430], "quaternion": [0, 0, 1, 0]}},
                                            {"index": 2, "flange": {"position_mm": [400, 0, 430], "quaternion": [0, 0, 1, 0]}}]})"),
      HasSubstr("poses[1].index"));
  const std::string outside =
      plan_file_error(R"({"poses": [{"flange": {"position_mm": [400, 0, 430], "quaternion": [0, 0, 1, 0]}},
                                   {"label": "low", "flange": {"position_mm": [400, 0, 50], "quaternion": [0, 0, 1, 0]}}]})");
  EXPECT_THAT(outside, HasSubstr("pose 1 (low)"));
  EXPECT_THAT(outside, HasSubstr("z 50.0 < min 100.0"));
}

}  // namespace
}  // namespace handeye
