// Known-answer tests of the whole solve on synthetic captures with fixed seeds.
#include "handeye/calib/calibration.h"
#include "handeye/calib/abb_pose.h"
#include "synthetic_cell.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <iostream>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

namespace handeye::calib {
namespace {

using synthetic::Capture;
using synthetic::PosePlan;
using synthetic::RobotNoise;
using synthetic::Scene;
using testing::rotation_error_deg;
using testing::translation_error_mm;

Capture standard_capture(std::size_t poses = 15, std::uint32_t seed = 11, RobotNoise robot = {}, Scene scene = {}) {
  PosePlan plan;
  plan.count = poses;
  plan.seed = seed;
  return synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan), synthetic::default_hand_eye(), robot, 2,
                            seed + 100);
}

TEST(Calibration, BundleRecoversKnownHandEye) {
  const Capture cap = standard_capture();
  const CalibrationResult r = calibrate(cap.dataset, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.method, Method::bundle);
  EXPECT_LT(translation_error_mm(r.hand_eye, cap.hand_eye), 0.02);
  EXPECT_LT(rotation_error_deg(r.hand_eye, cap.hand_eye), 0.03);
  std::cout << "rot err " << rotation_error_deg(r.hand_eye, cap.hand_eye) << " std "
            << r.uncertainty.rotation_std_deg[0] << " " << r.uncertainty.rotation_std_deg[1] << " "
            << r.uncertainty.rotation_std_deg[2] << " pos err " << translation_error_mm(r.hand_eye, cap.hand_eye)
            << " std " << r.uncertainty.position_std_mm[0] << " " << r.uncertainty.position_std_mm[1] << " "
            << r.uncertainty.position_std_mm[2] << " cond " << r.observability.condition_number << "\n";
  EXPECT_LT((r.sphere_centre_base - cap.sphere_centre_base).norm(), 0.02);
  // Radial residuals are the range noise times the normal's z component.
  EXPECT_GT(r.residual_rms_mm, 0.008);
  EXPECT_LT(r.residual_rms_mm, 0.02);
  EXPECT_LT(r.centre_rms_mm, 0.1);
  EXPECT_TRUE(r.uncertainty.valid);
  for (int k = 0; k < 3; ++k) {
    EXPECT_GT(r.uncertainty.position_std_mm[k], 0.0);
    EXPECT_LT(r.uncertainty.position_std_mm[k], 0.05);
  }
  EXPECT_LT(r.observability.condition_number, 80.0);
  EXPECT_FALSE(r.observability.weakest_direction.empty());
  // The chosen signs are the true ones.
  for (std::size_t i = 0; i < cap.dataset.poses.size(); ++i) {
    EXPECT_EQ(r.poses[i].y_sign, cap.true_centres_sensor[i].y() > 0 ? 1 : -1) << "pose " << i;
    EXPECT_FALSE(r.poses[i].outlier) << "pose " << i;
  }
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
}

TEST(Calibration, CentresMethodRecoversKnownHandEyeWithBothSigns) {
  const Capture cap = standard_capture();
  int plus = 0, minus = 0;
  for (const auto& p : cap.true_centres_sensor) (p.y() > 0 ? plus : minus)++;
  ASSERT_GT(plus, 2);
  ASSERT_GT(minus, 2);
  CalibrationOptions options;
  options.method = Method::centres;
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT(translation_error_mm(r.hand_eye, cap.hand_eye), 0.1);
  // Within 3 sigma of what it claims.
  const auto& u = r.uncertainty.rotation_std_deg;
  EXPECT_LT(rotation_error_deg(r.hand_eye, cap.hand_eye), 3.0 * std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]));
  for (std::size_t i = 0; i < cap.dataset.poses.size(); ++i) {
    EXPECT_EQ(r.sign_search.signs[i], cap.true_centres_sensor[i].y() > 0 ? 1 : -1) << "pose " << i;
  }
  EXPECT_GT(r.sign_search.next_best_cost_mm2, 100.0 * r.sign_search.best_cost_mm2);
}

TEST(Calibration, NegatedFlangeQuaternionsGiveTheSameAnswer) {
  Capture cap = standard_capture(12, 5);
  Dataset negated = cap.dataset;
  for (auto& pose : negated.poses) {
    auto q = abb_quaternion(pose.flange);
    for (auto& v : q) v = -v;
    pose.flange = isometry_from_abb(abb_position(pose.flange), q);
  }
  const CalibrationResult a = calibrate(cap.dataset, {});
  const CalibrationResult b = calibrate(negated, {});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT(translation_error_mm(a.hand_eye, b.hand_eye), 1e-6);
  EXPECT_LT(rotation_error_deg(a.hand_eye, b.hand_eye), 1e-6);
}

TEST(Calibration, FitsTheOpticalRadius) {
  Scene scene;
  scene.sphere_radius_mm = 12.74;  // what the laser sees
  Capture cap = standard_capture(15, 3, {}, scene);
  cap.dataset.sphere_radius_mm = 12.7;  // the certificate
  CalibrationOptions options;
  options.fit_radius = true;
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_TRUE(r.radius_fitted);
  EXPECT_NEAR(r.sphere_radius_mm, 12.74, 0.005);
  EXPECT_GT(r.sphere_radius_std_mm, 0.0);
  EXPECT_LT(translation_error_mm(r.hand_eye, cap.hand_eye), 0.03);
}

TEST(Calibration, RobotRepeatabilityIsAbsorbedAndReported) {
  const Capture cap = standard_capture(15, 21, RobotNoise{0.01, 0.005});
  const CalibrationResult r = calibrate(cap.dataset, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT(translation_error_mm(r.hand_eye, cap.hand_eye), 0.1);
  // The claimed 1-sigma includes the robot: clearly above the sensor-only level (~0.005 mm).
  EXPECT_GT(r.uncertainty.position_std_mm[0] + r.uncertainty.position_std_mm[1], 0.01);
}

TEST(Calibration, OutlierPoseIsFlaggedAndDroppedOnlyWhenAsked) {
  Capture cap = standard_capture(15, 13);
  // Pose 4 was reported 1.5 mm away from where the robot was.
  cap.dataset.poses[4].flange.translation() += Eigen::Vector3d(1.0, -0.8, 0.8);
  // Kept, the outlier widens the 1-sigma beyond the tolerance: refused, naming it.
  const CalibrationResult refused = calibrate(cap.dataset, {});
  ASSERT_EQ(refused.status, CalibrationStatus::beyond_tolerance) << refused.reason;
  EXPECT_NE(refused.reason.find("pose(s) 4 look like outliers"), std::string::npos) << refused.reason;
  CalibrationOptions accept;
  accept.accept_beyond_tolerance = true;
  const CalibrationResult flagged = calibrate(cap.dataset, accept);
  ASSERT_TRUE(flagged.ok()) << flagged.reason;
  EXPECT_TRUE(flagged.poses[4].outlier);
  EXPECT_FALSE(flagged.poses[4].dropped);
  for (std::size_t i = 0; i < flagged.poses.size(); ++i) {
    if (i != 4) {
      EXPECT_FALSE(flagged.poses[i].outlier) << "pose " << i;
    }
  }
  ASSERT_FALSE(flagged.warnings.empty());
  CalibrationOptions options;
  options.drop_outliers = true;
  const CalibrationResult dropped = calibrate(cap.dataset, options);
  ASSERT_TRUE(dropped.ok()) << dropped.reason;
  EXPECT_TRUE(dropped.poses[4].dropped);
  EXPECT_FALSE(dropped.poses[4].in_bundle);
  EXPECT_LT(translation_error_mm(dropped.hand_eye, cap.hand_eye), 0.03);
  EXPECT_LT(rotation_error_deg(dropped.hand_eye, cap.hand_eye), 0.03);
}

// A robot that reports one reached pose a long way off (1e300 mm: a device that lies) leaves the
// solver short of convergence. Whatever the options, the answer is a refusal with its reason or
// an X that converged, with a real claimed 1-sigma, near the truth: never a perfect claim of zero.
TEST(Calibration, ANonConvergedSolveOrAClaimOfZeroIsNeverASolution) {
  Capture cap = standard_capture(15, 13);
  cap.dataset.poses[4].flange.translation().x() = 1e300;
  CalibrationOptions accept;
  accept.accept_beyond_tolerance = true;
  CalibrationOptions drop;
  drop.drop_outliers = true;
  drop.accept_beyond_tolerance = true;
  for (const auto& [name, options] :
       std::vector<std::pair<std::string, CalibrationOptions>>{{"default", {}}, {"accept", accept}, {"drop", drop}}) {
    const CalibrationResult r = calibrate(cap.dataset, options);
    if (!r.ok()) {
      EXPECT_FALSE(r.reason.empty()) << name;
      continue;
    }
    EXPECT_NE(name, "default") << "kept, a pose 1e300 mm off cannot give a solution";
    EXPECT_TRUE(r.converged) << name;
    ASSERT_TRUE(r.claimed.valid) << name;
    for (int k = 0; k < 3; ++k) {
      EXPECT_GT(r.claimed.position_std_mm[k], 0.0) << name;
      EXPECT_GT(r.claimed.rotation_std_deg[k], 0.0) << name;
    }
    EXPECT_LT(translation_error_mm(r.hand_eye, cap.hand_eye), 0.05) << name;
  }
}

TEST(Calibration, SpikesInTheProfilesDoNotMoveTheAnswer) {
  Scene scene;
  scene.spikes = 4;
  const Capture cap = standard_capture(15, 17, {}, scene);
  const CalibrationResult r = calibrate(cap.dataset, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT(translation_error_mm(r.hand_eye, cap.hand_eye), 0.03);
  EXPECT_LT(rotation_error_deg(r.hand_eye, cap.hand_eye), 0.03);
}

TEST(Calibration, PureTranslationsAreRefused) {
  Scene scene;
  // Same orientation for every pose, different positions: rebuild profiles from those poses.
  std::vector<Eigen::Isometry3d> sensors;
  const auto planned = synthetic::plan_sensor_poses(scene, PosePlan{});
  for (std::size_t k = 0; k < 8; ++k) {
    Eigen::Isometry3d s = planned[0];
    s.translation() += Eigen::Vector3d(0.0, 2.0 * static_cast<double>(k) - 7.0, 0.5 * static_cast<double>(k));
    sensors.push_back(s);
  }
  const Capture translated = synthetic::capture(scene, sensors, synthetic::default_hand_eye(), {}, 1, 4);
  const CalibrationResult r = calibrate(translated.dataset, {});
  EXPECT_EQ(r.status, CalibrationStatus::degenerate);
  EXPECT_NE(r.reason.find("do not rotate"), std::string::npos) << r.reason;
}

TEST(Calibration, RotationsAboutOneAxisAreRefused) {
  Scene scene;
  std::vector<Eigen::Isometry3d> sensors;
  const auto planned = synthetic::plan_sensor_poses(scene, PosePlan{});
  for (std::size_t k = 0; k < 10; ++k) {
    Eigen::Isometry3d s = Eigen::Isometry3d::Identity();
    // Yaw only (about base z), tilted the same way every time.
    s.linear() = Eigen::AngleAxisd(0.25 * static_cast<double>(k), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                 planned[0].rotation();
    const Eigen::Vector3d p(-8.0 + 1.5 * static_cast<double>(k),
                            (k % 2 ? 1.0 : -1.0) * (5.0 + 0.4 * static_cast<double>(k)), 2.0);
    s.translation() = scene.sphere_centre_base - s.rotation() * p;
    sensors.push_back(s);
  }
  const Capture cap = synthetic::capture(scene, sensors, synthetic::default_hand_eye(), {}, 1, 9);
  const CalibrationResult r = calibrate(cap.dataset, {});
  EXPECT_EQ(r.status, CalibrationStatus::degenerate);
  EXPECT_NE(r.reason.find("share one axis"), std::string::npos) << r.reason;
}

TEST(Calibration, SmallTiltAboutSecondAxisIsOnlyAWarningOrRefusalNeverSilent) {
  PosePlan plan;
  plan.tilt_min_deg = 0.5;
  plan.tilt_max_deg = 1.0;
  Scene scene;
  const Capture cap =
      synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan), synthetic::default_hand_eye(), {}, 1, 3);
  const CalibrationResult r = calibrate(cap.dataset, {});
  std::cout << "small tilts: " << to_string(r.status) << " cond " << r.observability.condition_number << " " << r.reason
            << "\n";
  if (r.ok()) {
    EXPECT_GT(r.observability.condition_number, 80.0);
    ASSERT_FALSE(r.warnings.empty());
    EXPECT_NE(r.warnings.front().find("weakly conditioned"), std::string::npos) << r.warnings.front();
  } else {
    EXPECT_EQ(r.status, CalibrationStatus::degenerate) << r.reason;
  }
}

TEST(Calibration, TooFewPosesAreRefusedWithTheReason) {
  const Capture cap = standard_capture(4, 23);
  const CalibrationResult r = calibrate(cap.dataset, {});
  EXPECT_EQ(r.status, CalibrationStatus::too_few_poses);
  EXPECT_NE(r.reason.find("need at least 5"), std::string::npos) << r.reason;
}

TEST(Calibration, PosesWithoutTheSphereAreExcludedByName) {
  Capture cap = standard_capture(8, 29);
  cap.dataset.poses[2].profiles = {{{-5.0, -30.0}, {0.0, -30.0}, {5.0, -30.0}}};  // table only, 3 points
  CalibrationOptions options;
  options.accept_beyond_tolerance = true;  // 7 poses: about the exclusion here, not the 1-sigma
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_FALSE(r.poses[2].in_bundle);
  EXPECT_FALSE(r.poses[2].centre_used);
  EXPECT_FALSE(r.poses[2].excluded_reason.empty());
  EXPECT_EQ(r.poses[2].y_sign, 0);
}

TEST(Calibration, GivenCentresWithKnownSignsSolveWithoutProfiles) {
  const Capture cap = standard_capture(10, 31);
  Dataset d;
  d.sphere_radius_mm = 12.7;
  for (std::size_t i = 0; i < cap.dataset.poses.size(); ++i) {
    DatasetPose p;
    p.flange = cap.dataset.poses[i].flange;
    p.sphere_centre_sensor_mm = cap.true_centres_sensor[i];
    p.y_sign_known = i % 2 == 0;
    d.poses.push_back(p);
  }
  CalibrationOptions options;
  options.method = Method::centres;
  const CalibrationResult r = calibrate(d, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT(translation_error_mm(r.hand_eye, cap.hand_eye), 1e-6);
  EXPECT_LT(rotation_error_deg(r.hand_eye, cap.hand_eye), 1e-6);
  // Without profiles the bundle has nothing to adjust and says what to do.
  const CalibrationResult b = calibrate(d, {});
  EXPECT_EQ(b.status, CalibrationStatus::too_few_poses);
  EXPECT_NE(b.reason.find("--method centres"), std::string::npos) << b.reason;
}

}  // namespace
}  // namespace handeye::calib
