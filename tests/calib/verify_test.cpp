// Verify an accepted X with new poses: pass, fail on a moved bracket, a moved sphere is not a
// drift of X, recorded fits are reused, data in the wrong units are refused.
#include "handeye/calib/verify.h"
#include "synthetic_cell.h"

#include <gtest/gtest.h>

#include <cmath>

namespace handeye::calib {
namespace {

synthetic::Capture new_poses(const Eigen::Isometry3d& x, std::uint32_t seed,
                             Eigen::Vector3d sphere = {400.0, 0.0, 60.0}) {
  synthetic::Scene scene;
  scene.sphere_centre_base = sphere;
  synthetic::PosePlan plan;
  plan.count = 15;
  plan.seed = seed;
  return synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan), x, synthetic::RobotNoise{0.01, 0.005}, 2,
                            seed + 100);
}

VerifyProblem problem_for(const synthetic::Capture& cap) {
  VerifyProblem p;
  p.hand_eye = synthetic::default_hand_eye();  // the accepted X
  p.sphere_centre_base = Eigen::Vector3d(400.0, 0.0, 60.0);
  p.sphere_radius_mm = 12.7;
  p.poses = cap.dataset.poses;
  return p;
}

TEST(Verify, UnchangedCellPasses) {
  const VerifyResult r = verify(problem_for(new_poses(synthetic::default_hand_eye(), 41)));
  ASSERT_EQ(r.status, VerifyStatus::pass) << r.reason;
  EXPECT_TRUE(r.passed());
  EXPECT_TRUE(r.resolved);
  // No drift: what is left is within 3x the re-solve's claimed 1-sigma.
  const auto& u = r.uncertainty;
  EXPECT_LT(r.drift_translation_mm.norm(),
            3.0 * std::hypot(u.position_std_mm[0], u.position_std_mm[1], u.position_std_mm[2]));
  EXPECT_LT(r.drift_rotation_deg,
            3.0 * std::hypot(u.rotation_std_deg[0], u.rotation_std_deg[1], u.rotation_std_deg[2]));
  EXPECT_LT(r.sphere_shift_mm, 0.05);
  EXPECT_LT(r.stored_residual_rms_mm, 0.05);
  EXPECT_TRUE(r.plausibility.plausible);
  EXPECT_EQ(r.fits.size(), 15u);
  EXPECT_TRUE(r.warnings.empty());
}

TEST(Verify, MovedBracketFailsWithTheDrift) {
  Eigen::Isometry3d bumped = synthetic::default_hand_eye();
  bumped.translation() += Eigen::Vector3d(0.3, -0.2, 0.1);
  const VerifyResult r = verify(problem_for(new_poses(bumped, 43)));
  ASSERT_EQ(r.status, VerifyStatus::fail) << r.reason;
  EXPECT_NEAR(r.drift_translation_mm.x(), 0.3, 0.06);
  EXPECT_NEAR(r.drift_translation_mm.y(), -0.2, 0.06);
  EXPECT_NE(r.reason.find("recalibrate"), std::string::npos) << r.reason;
  EXPECT_GT(r.stored_residual_rms_mm, 0.05);
}

// A drift just past the tolerance, measured against an accepted X that itself was known only to
// 0.05 mm, is within what the two estimates' noise allows: not a "recalibrate".
TEST(Verify, ADriftPastTheToleranceByLessThanItsNoiseIsInconclusive) {
  Eigen::Isometry3d bumped = synthetic::default_hand_eye();
  bumped.translation() += Eigen::Vector3d(0.12, -0.09, 0.06);  // 0.161 mm
  VerifyProblem p = problem_for(new_poses(bumped, 43));
  p.stored_position_std_mm = 0.05;
  p.stored_rotation_std_deg = 0.03;
  const VerifyResult r = verify(p);
  ASSERT_EQ(r.status, VerifyStatus::inconclusive) << r.reason;
  EXPECT_GT(r.drift_translation_mm.norm(), p.tolerance.position_mm) << r.reason;
  EXPECT_GE(r.drift_std_mm, 0.05);
  EXPECT_NE(r.reason.find("beyond the tolerance by less than 2 sigma"), std::string::npos) << r.reason;
  // The same drift against an accepted X known exactly: its noise is the new poses' alone, and a
  // drift that large beyond it fails.
  const double new_std = std::sqrt(r.drift_std_mm * r.drift_std_mm - 0.05 * 0.05);
  p.stored_position_std_mm = 0.0;
  p.tolerance.position_mm = r.drift_translation_mm.norm() - 3.0 * new_std;
  ASSERT_GT(p.tolerance.position_mm, new_std);  // else the verdict would be "determine X only to"
  const VerifyResult strict = verify(p);
  EXPECT_EQ(strict.status, VerifyStatus::fail) << strict.reason;
  EXPECT_NEAR(strict.drift_std_mm, new_std, 1e-9);
}

TEST(Verify, MovedSphereIsNotADriftOfX) {
  const VerifyResult r = verify(problem_for(new_poses(synthetic::default_hand_eye(), 47, {402.0, 0.5, 60.0})));
  ASSERT_EQ(r.status, VerifyStatus::pass) << r.reason;
  EXPECT_NEAR(r.sphere_shift_mm, std::hypot(2.0, 0.5), 0.05);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("sphere centre moved"), std::string::npos);
}

TEST(Verify, RecordedFitsAreReused) {
  VerifyProblem p = problem_for(new_poses(synthetic::default_hand_eye(), 53));
  for (auto& pose : p.poses) {
    pose.fit = fit_pose(pose, 12.7);
    pose.fit->arc.inliers.resize(pose.fit->arc.inliers.size() - 3);  // marks it as the recorded one
  }
  const VerifyResult r = verify(p);
  ASSERT_EQ(r.fits.size(), p.poses.size());
  for (std::size_t i = 0; i < p.poses.size(); ++i) EXPECT_EQ(r.fits[i].arc.inliers, p.poses[i].fit->arc.inliers);
  EXPECT_EQ(r.status, VerifyStatus::pass) << r.reason;
}

TEST(Verify, PositionsInMetresAreImplausible) {
  VerifyProblem p = problem_for(new_poses(synthetic::default_hand_eye(), 59));
  for (auto& pose : p.poses) pose.flange.translation() /= 1000.0;
  const VerifyResult r = verify(p);
  EXPECT_EQ(r.status, VerifyStatus::implausible) << r.reason;
  EXPECT_FALSE(r.passed());
}

TEST(Verify, FewPosesAreInconclusiveNotAPass) {
  VerifyProblem p = problem_for(new_poses(synthetic::default_hand_eye(), 61));
  p.poses.resize(4);
  const VerifyResult r = verify(p);
  EXPECT_EQ(r.status, VerifyStatus::inconclusive) << r.reason;
  EXPECT_NE(r.reason.find("determine X only to"), std::string::npos) << r.reason;
}

}  // namespace
}  // namespace handeye::calib
