// The default solve of a real recording (tests/calib/data/README.md): a 12.7 mm ball seen from
// 10 poses by a line scanner on a real robot. Nothing is known about the cell beyond the
// recording, so the figures asserted are the ones the data can check: how close every inlier
// point lies to the solved sphere, and whether the claimed 1-sigma of X agrees with the spread of
// the leave-one-pose-out solves (the claim is per axis the larger of the two, so the jackknife
// may not exceed it, and a claim far above the jackknife would be a claim the data do not show).
#include "handeye/calib/calibration.h"
#include "handeye/records/dataset_json.h"
#include "real_recordings.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>

namespace handeye::calib {
namespace {

using testing::kBall;

TEST(RealData, BallDefaultSolveFitsThePointsAndClaimsWhatTheJackknifeShows) {
  const Dataset dataset = load_dataset_file(kBall);
  ASSERT_EQ(dataset.poses.size(), 10u);
  CalibrationOptions options;
  options.accept_beyond_tolerance = true;  // the tolerance is the cell's business, not this test's
  // The sensor frame's origin and the ends of what the recording's profiles span (x -60 to 60 mm,
  // z -28 to 23 mm): the scanner's model, and so its range, is not known.
  options.work_points = {{"origin", {0.0, 0.0}},
                         {"z low", {0.0, -28.0}},
                         {"z high", {0.0, 23.0}},
                         {"x low", {-60.0, 0.0}},
                         {"x high", {60.0, 0.0}}};
  const CalibrationResult r = calibrate(dataset, options);
  ASSERT_TRUE(r.ok()) << to_string(r.status) << ": " << r.reason;
  ASSERT_TRUE(r.jackknife.valid) << r.jackknife.skipped;
  ASSERT_EQ(r.work_points.size(), options.work_points.size());
  for (const auto& w : r.work_points) {
    std::cout << "work point " << w.name << " (" << w.sensor_mm.x() << ", " << w.sensor_mm.y() << "): 95 % "
              << w.bound_95_mm << " mm, X alone " << w.hand_eye_bound_95_mm << " mm (1-sigma X " << w.hand_eye_sigma_mm
              << ", robot " << w.robot_sigma_mm << ", sensor " << w.sensor_sigma_mm << ")\n";
    EXPECT_GT(w.bound_95_mm, w.hand_eye_bound_95_mm);
    EXPECT_GT(w.hand_eye_bound_95_mm, 0.0);
    EXPECT_TRUE(w.flange_mm.isApprox(r.hand_eye * Eigen::Vector3d(w.sensor_mm.x(), 0.0, w.sensor_mm.y())));
  }
  ASSERT_TRUE(r.claimed.valid);

  std::cout << "all-points sphere rms " << r.residual_rms_mm << " mm, range noise " << r.range_noise_mm
            << " mm, robot noise used " << r.robot_noise.used.position_mm << " mm " << r.robot_noise.used.rotation_deg
            << " deg; robot model " << r.robot_model.chosen << "\n";
  for (const auto& c : r.robot_model.candidates)
    std::cout << "  " << c.model << ": held-out rms " << c.held_out_rms_mm << " mm, all points " << c.all_points_rms_mm
              << " mm, " << c.held_out_gain_se << " standard errors better than white\n";
  std::cout << "part error 95 % " << r.part_error.bound_95_mm << " mm, held-out coverage "
            << r.part_error.held_out_coverage << " of " << r.part_error.held_out_points << "\n";
  // Every inlier point's distance to the solved sphere with the bundle's X.
  EXPECT_LE(r.residual_rms_mm, 0.39);

  for (int a = 0; a < 3; ++a) {
    const double jp = r.jackknife.position_std_mm[a], cp = r.claimed.position_std_mm[a];
    const double jr = r.jackknife.rotation_std_deg[a], cr = r.claimed.rotation_std_deg[a];
    std::cout << "axis " << a << ": position jackknife " << jp << " claim " << cp << " mm (covariance "
              << r.uncertainty.position_std_mm[a] << "); rotation jackknife " << jr << " claim " << cr
              << " deg (covariance " << r.uncertainty.rotation_std_deg[a] << ")\n";
    EXPECT_LE(jp, 1.5 * cp) << "position axis " << a;
    EXPECT_LE(jr, 1.5 * cr) << "rotation axis " << a;
    EXPECT_LE(cp, 2.5 * jp) << "position axis " << a;
    EXPECT_LE(cr, 2.5 * jr) << "rotation axis " << a;
  }
}

TEST(RealData, CentresAndBundleGatesAgreeWhenTheirXAgree) {
  const Dataset dataset = load_dataset_file(kBall);
  CalibrationOptions options;
  options.accept_beyond_tolerance = true;
  options.jackknife = false;  // the gate's verdict, not the claim
  const CalibrationResult bundle = calibrate(dataset, options);
  options.method = Method::centres;
  const CalibrationResult centres = calibrate(dataset, options);
  const double angle_deg =
      Eigen::AngleAxisd(bundle.hand_eye.rotation().transpose() * centres.hand_eye.rotation()).angle() * 180.0 /
      3.14159265358979;
  std::cout << "bundle " << to_string(bundle.status) << ", centres " << to_string(centres.status) << " ("
            << centres.reason << "); X differ by " << angle_deg << " deg, "
            << (bundle.hand_eye.translation() - centres.hand_eye.translation()).norm() << " mm\n";
  ASSERT_TRUE(bundle.ok()) << bundle.reason;
  ASSERT_LT(angle_deg, 0.5);
  EXPECT_EQ(centres.plausibility.plausible, bundle.plausibility.plausible) << centres.reason;
}

}  // namespace
}  // namespace handeye::calib

namespace handeye::calib {
namespace {

// The sphere's optical radius as a parameter: the bundle must converge to a radius near the
// stated one (a free radius once ran off to metres here) and agree with the centres method's
// radius within their combined 2-sigma.
TEST(RealData, FittedRadiusConvergesAndAgreesWithTheCentres) {
  const Dataset dataset = load_dataset_file(kBall);
  CalibrationOptions options;
  options.accept_beyond_tolerance = true;
  options.jackknife = false;
  options.fit_radius = true;
  const CalibrationResult bundle = calibrate(dataset, options);
  options.method = Method::centres;
  const CalibrationResult centres = calibrate(dataset, options);
  std::cout << "fitted radius: bundle " << bundle.sphere_radius_mm << " +- " << bundle.sphere_radius_std_mm << " mm ("
            << to_string(bundle.status) << "), centres " << centres.sphere_radius_mm << " +- "
            << centres.sphere_radius_std_mm << " mm (" << to_string(centres.status) << ")\n";
  ASSERT_TRUE(bundle.ok()) << bundle.reason;
  ASSERT_TRUE(centres.ok()) << centres.reason;
  ASSERT_TRUE(bundle.radius_fitted);
  ASSERT_TRUE(centres.radius_fitted);
  EXPECT_GT(bundle.sphere_radius_std_mm, 0.0);
  EXPECT_LT(std::abs(bundle.sphere_radius_mm - dataset.sphere_radius_mm), 0.1 * dataset.sphere_radius_mm);
  const double combined = std::hypot(bundle.sphere_radius_std_mm, centres.sphere_radius_std_mm);
  EXPECT_LE(std::abs(bundle.sphere_radius_mm - centres.sphere_radius_mm), 2.0 * combined);
}

}  // namespace
}  // namespace handeye::calib
