// The error at the configuration's work points (CalibrationResult::work_points): the 95 % ball
// radius of a Gaussian error, and X's part of it checked against the truth of synthetic captures
// (true X against solved X at the work point) over many seeds.
#include "handeye/calib/calibration.h"
#include "part_error.h"
#include "synthetic_cell.h"

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include <iostream>

namespace handeye::calib {
namespace {

TEST(WorkPoint, BallRadiusIsTheQuantileOfTheErrorsLength) {
  // Isotropic: the chi-square 3-dof quantile, sqrt(7.815) sigma; along one direction: 1.96 sigma.
  EXPECT_NEAR(gaussian_ball_radius(4.0 * Eigen::Matrix3d::Identity()), 2.0 * 2.7955, 0.003);
  EXPECT_NEAR(gaussian_ball_radius(Eigen::Vector3d(0.0, 0.0, 9.0).asDiagonal()), 3.0 * 1.95996, 0.003);
  // Two equal directions: chi-square 2 dof, sqrt(-2 ln 0.05) = 2.4477 sigma, whatever the frame.
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Matrix3d plane = r * Eigen::Vector3d(1.0, 1.0, 0.0).asDiagonal() * r.transpose();
  EXPECT_NEAR(gaussian_ball_radius(plane), 2.4477, 0.003);
  EXPECT_EQ(gaussian_ball_radius(Eigen::Matrix3d::Zero()), 0.0);
}

TEST(WorkPoint, LargerCovarianceCoversBothInEveryDirection) {
  Eigen::Matrix3d a, b;
  a << 4, 1, 0, 1, 2, 0.5, 0, 0.5, 1;
  b << 1, 0, 0, 0, 5, -1, 0, -1, 0.5;
  const Eigen::Matrix3d m = larger_covariance(a, b);
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m - a).eigenvalues().minCoeff(), -1e-9);
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m - b).eigenvalues().minCoeff(), -1e-9);
  EXPECT_LT(m.trace(), (a + b).trace());  // not simply the sum
  EXPECT_TRUE(larger_covariance(a, 0.5 * a).isApprox(a));
}

// The near and far ends of a 190-400 mm range about its middle, and a point off to the side.
std::vector<WorkPoint> cell_work_points() {
  return {{"near", {0.0, 105.0}}, {"far", {0.0, -105.0}}, {"side", {30.0, 0.0}}, {"origin", {0.0, 0.0}}};
}

TEST(WorkPoint, XsErrorAtTheWorkPointsIsWithinItsBoundAtTheStatedRate) {
  std::size_t points = 0, covered = 0;
  double bound_sum = 0.0, error_sum = 0.0;
  constexpr std::uint32_t kSeeds = 40;
  for (std::uint32_t seed = 300; seed < 300 + kSeeds; ++seed) {
    synthetic::Scene scene;
    synthetic::PosePlan plan;
    plan.count = 12;
    plan.seed = seed;
    const synthetic::Capture cap = synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan),
                                                      synthetic::default_hand_eye(), {0.05, 0.025}, 1, seed + 900);
    CalibrationOptions options;
    options.robot = {0.01, 0.005};
    options.accept_beyond_tolerance = true;
    options.work_points = cell_work_points();
    const CalibrationResult r = calibrate(cap.dataset, options);
    ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << r.reason;
    ASSERT_EQ(r.work_points.size(), options.work_points.size());
    for (const auto& b : r.work_points) {
      const Eigen::Vector3d q(b.sensor_mm.x(), 0.0, b.sensor_mm.y());
      EXPECT_TRUE(b.flange_mm.isApprox(r.hand_eye * q));
      const double error = (cap.hand_eye * q - r.hand_eye * q).norm();
      // The whole error's bound holds X's part and more.
      EXPECT_GT(b.bound_95_mm, b.hand_eye_bound_95_mm);
      EXPECT_GT(b.robot_sigma_mm, 0.0);
      EXPECT_GT(b.sensor_sigma_mm, 0.0);
      covered += error <= b.hand_eye_bound_95_mm ? 1 : 0;
      bound_sum += b.hand_eye_bound_95_mm;
      error_sum += error;
      ++points;
    }
  }
  const double coverage = static_cast<double>(covered) / static_cast<double>(points);
  std::cout << "work points: X's error within its 95 % bound at " << covered << " of " << points << " (" << coverage
            << "), mean bound " << bound_sum / static_cast<double>(points) << " mm, mean error "
            << error_sum / static_cast<double>(points) << " mm\n";
  EXPECT_GT(coverage, 0.92);
  EXPECT_LT(coverage, 0.99);
}

TEST(WorkPoint, NoneAskedForNoneGiven) {
  synthetic::Scene scene;
  synthetic::PosePlan plan;
  plan.count = 10;
  const synthetic::Capture cap = synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan),
                                                    synthetic::default_hand_eye(), {0.01, 0.005}, 1, 5);
  CalibrationOptions options;
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_TRUE(r.work_points.empty());
  options.method = Method::centres;
  options.work_points = cell_work_points();
  EXPECT_TRUE(calibrate(cap.dataset, options).work_points.empty());  // the bundle's figures only
}

}  // namespace
}  // namespace handeye::calib
