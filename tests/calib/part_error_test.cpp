// The error at the part (CalibrationResult::part_error): its 95 % bound, checked on held-out
// poses of synthetic captures whose robot is noisier than stated: the held-out points' distances
// to the sphere solved without their pose fall within their bound 95 +/- 3 % of the time.
#include "handeye/calib/calibration.h"
#include "synthetic_cell.h"

#include <gtest/gtest.h>

#include <iostream>

namespace handeye::calib {
namespace {

TEST(PartError, HeldOutPointsFallWithinTheirBoundAtTheStatedRate) {
  std::size_t points = 0;
  double covered = 0.0;
  for (const std::uint32_t seed : {61u, 62u}) {
    synthetic::Scene scene;
    synthetic::PosePlan plan;
    plan.count = 15;
    plan.seed = seed;
    const synthetic::Capture cap = synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan),
                                                      synthetic::default_hand_eye(), {0.05, 0.025}, 2, seed + 500);
    CalibrationOptions options;
    options.robot = {0.01, 0.005};
    options.accept_beyond_tolerance = true;
    const CalibrationResult r = calibrate(cap.dataset, options);
    ASSERT_TRUE(r.ok()) << r.reason;
    const PartErrorBound& e = r.part_error;
    ASSERT_TRUE(e.valid);
    ASSERT_GT(e.held_out_points, 100u);
    std::cout << "seed " << seed << ": model " << r.robot_model.chosen << ", bound " << e.bound_95_mm << " mm (X "
              << e.hand_eye_sigma_mm << ", robot " << e.robot_sigma_mm << ", sensor " << e.sensor_sigma_mm
              << "), held-out coverage " << e.held_out_coverage << "\n";
    EXPECT_GT(e.bound_95_mm, 1.96 * e.sensor_sigma_mm);
    points += e.held_out_points;
    covered += e.held_out_coverage * static_cast<double>(e.held_out_points);
  }
  const double coverage = covered / static_cast<double>(points);
  EXPECT_GT(coverage, 0.92);
  EXPECT_LT(coverage, 0.98);
}

}  // namespace
}  // namespace handeye::calib
