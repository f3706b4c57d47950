// The grazing-incidence range correction (calib/optics.h) on the real 12.7 mm ball
// (tests/calib/data/README.md): the residuals of every profile's arc against incidence, read as
// the median per 10 deg band, with and without the correction.
#include "handeye/calib/calibration.h"
#include "handeye/calib/dataset.h"
#include "handeye/calib/pose_fit.h"
#include "handeye/records/dataset_json.h"
#include "real_recordings.h"
#include "robust_stats.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <random>
#include <string>

namespace handeye::calib {
namespace {

using testing::kBall;

struct Bands {
  std::map<int, double> median_mm;  // band start (deg) -> median residual
  double spread_mm = 0.0;           // largest minus smallest band median
  double mean_bias_mm = 0.0;
};

// Residuals to each pose's own circle of the points that circle was fitted to; bands of fewer
// than 50 points are left out (too few to read a median to 0.01 mm at this noise).
Bands residual_bands(const Dataset& dataset, const ArcFitOptions& options, double lo_deg, double hi_deg) {
  std::map<int, std::vector<double>> by_band;
  double bias_sum = 0.0;
  int fits = 0;
  for (const auto& pose : dataset.poses) {
    const PoseFit fit = fit_pose(pose, dataset.sphere_radius_mm, options);
    if (!fit.usable()) continue;
    bias_sum += fit.arc.grazing_bias_mm;
    ++fits;
    for (const auto& p : arc_points(pose, fit)) {
      const double theta = std::acos(incidence_cos(p, fit.arc.circle, dataset.sphere_radius_mm)) * 180.0 / M_PI;
      if (theta < lo_deg || theta >= hi_deg) continue;
      by_band[static_cast<int>(theta / 10.0) * 10].push_back((p - fit.arc.circle.centre).norm() -
                                                             fit.arc.circle.radius);
    }
  }
  Bands bands;
  double lo = 1e9, hi = -1e9;
  for (auto& [band, e] : by_band) {
    if (e.size() < 50) continue;
    const double m = median(e);
    bands.median_mm[band] = m;
    lo = std::min(lo, m);
    hi = std::max(hi, m);
  }
  bands.spread_mm = hi - lo;
  bands.mean_bias_mm = fits > 0 ? bias_sum / fits : 0.0;
  return bands;
}

TEST(Optics, GrazingCorrectionFlattensTheResidualsAgainstIncidence) {
  const Dataset dataset = load_dataset_file(kBall);
  ArcFitOptions as_read;
  as_read.max_incidence_deg = 85.0;  // the same points, not corrected
  ArcFitOptions corrected;
  corrected.optics.correct = true;
  const Bands before = residual_bands(dataset, as_read, 0.0, 85.0);
  const Bands after = residual_bands(dataset, corrected, 0.0, 85.0);
  for (const auto& [band, m] : before.median_mm)
    std::cout << band << "-" << band + 10 << " deg: median " << m << " mm as read, "
              << (after.median_mm.count(band) ? std::to_string(after.median_mm.at(band)) : "(under 50 points)")
              << " corrected\n";
  std::cout << "spread " << before.spread_mm << " mm as read, " << after.spread_mm << " mm corrected; mean a "
            << after.mean_bias_mm << " mm\n";
  EXPECT_GT(after.mean_bias_mm, 0.0);
  EXPECT_LT(after.spread_mm, 0.5 * before.spread_mm);
}

// A profile across a sphere read with the model's own grazing error: the arc fit with the
// correction recovers a and the cut offset d; as read, trimmed at 75 deg, d is off.
TEST(Optics, RecoversAKnownGrazingErrorAndTheOffset) {
  const double big_r = 12.7, d = 7.0, a = 0.3, noise = 0.02;
  const double r = std::sqrt(big_r * big_r - d * d);
  const Circle truth{{1.0, 60.0}, r};
  OpticsOptions optics;
  optics.correct = true;
  std::mt19937 rng(7);
  std::normal_distribution<double> gauss(0.0, noise);
  std::vector<Eigen::Vector2d> points;
  for (double phi = -89.0; phi <= 89.0; phi += 0.25) {
    const Eigen::Vector2d p(truth.centre.x() + r * std::sin(phi * M_PI / 180.0),
                            truth.centre.y() + r * std::cos(phi * M_PI / 180.0));
    // The model is a function of the incidence of the point as read: the reading z solves
    // z - bias(z) = true z (monotone in z, so bisection).
    double lo = p.y(), hi = p.y() + 10.0;
    for (int k = 0; k < 60; ++k) {
      const double z = 0.5 * (lo + hi);
      const Eigen::Vector2d q(p.x(), z);
      (z - range_bias_mm(incidence_cos(q, truth, big_r), a, optics) < p.y() ? lo : hi) = z;
    }
    points.emplace_back(p.x(), 0.5 * (lo + hi) + gauss(rng));
  }
  ArcFitProblem problem{points, big_r, {}};
  problem.options.optics = optics;
  const ArcFitResult corrected = fit_sphere_arc(problem);
  problem.options.optics.correct = false;
  const ArcFitResult as_read = fit_sphere_arc(problem);
  ASSERT_TRUE(corrected.ok()) << corrected.reason;
  ASSERT_TRUE(as_read.ok()) << as_read.reason;
  std::cout << "a " << corrected.grazing_bias_mm << " +- " << corrected.grazing_bias_std_mm << " (true " << a << "); d "
            << corrected.offset_mm << " corrected, " << as_read.offset_mm << " as read (true " << d << ")\n";
  EXPECT_TRUE(corrected.grazing_bias_estimated);
  EXPECT_NEAR(corrected.grazing_bias_mm, a, 3.0 * corrected.grazing_bias_std_mm + 0.01);
  EXPECT_NEAR(corrected.offset_mm, d, 3.0 * corrected.offset_std_mm + 0.01);
  EXPECT_LT(std::abs(corrected.offset_mm - d), std::abs(as_read.offset_mm - d));
}

// What the correction does to the run (docs/calibration.md reports these): it is off by default
// because the real X's held-out prediction does not improve with it.
TEST(Optics, RunFiguresWithAndWithoutTheCorrection) {
  const Dataset dataset = load_dataset_file(kBall);
  for (const bool correct : {false, true}) {
    CalibrationOptions options;
    options.accept_beyond_tolerance = true;
    options.arc.optics.correct = correct;
    const CalibrationResult r = calibrate(dataset, options);
    ASSERT_TRUE(r.ok()) << r.reason;
    std::cout << (correct ? "corrected" : "as read") << ": model " << r.robot_model.chosen << ", all-points rms "
              << r.residual_rms_mm << " mm";
    for (const auto& c : r.robot_model.candidates) std::cout << "; " << c.model << " held-out " << c.held_out_rms_mm;
    std::cout << "\n";
  }
}

}  // namespace
}  // namespace handeye::calib
