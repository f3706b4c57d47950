#pragma once
// One laser profile across the sphere: find the arc that lies on the sphere among the table, the
// stem, spikes and grazing-angle points, fit its circle and turn it into the sphere centre's
// offset from the laser plane, d = sqrt(R^2 - r^2).
#include "handeye/calib/circle_fit.h"
#include "handeye/calib/optics.h"

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace handeye::calib {

struct ArcFitOptions {
  double ransac_threshold_mm = 0.15;  // inlier band while searching
  int ransac_iterations = 400;
  std::uint32_t seed = 1;            // fixed: the same profile always gives the same arc
  double min_inlier_band_mm = 0.03;  // floor of the refined band (3.5 x robust rms)
  std::size_t min_inliers = 12;
  double min_arc_deg = 20.0;
  double max_incidence_deg = 75.0;     // without the optics correction, more oblique points are dropped
  OpticsOptions optics;                // the range error at grazing incidence (optics.h)
  double max_radius_excess_mm = 0.25;  // r may exceed R by this much (noise) before refusal
  double min_offset_fraction = 0.10;   // d / R below this: the sign and size of d are unreliable
  double max_offset_fraction = 0.97;   // d / R above this: the circle is too small to fit
};

struct ArcFitProblem {
  std::vector<Eigen::Vector2d> points_mm;  // (x, z) in the sensor frame, invalid points removed
  double sphere_radius_mm = 12.7;
  ArcFitOptions options;
};

enum class ArcFitStatus {
  ok,
  too_few_points,
  no_arc_found,
  too_few_inliers,
  arc_too_short,
  radius_too_large,
  offset_ill_conditioned,  // circle and inliers are valid (bundle can use them); d is not
};

struct ArcFitResult {
  ArcFitStatus status = ArcFitStatus::no_arc_found;
  std::string reason;                                    // empty when ok
  Circle circle;                                         // (xc, zc), r
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // of (xc, zc, r)
  std::vector<std::size_t> inliers;                      // indices into points_mm
  double rms_mm = 0.0;                                   // orthogonal distance of the inliers
  double arc_angle_deg = 0.0;
  double offset_mm = 0.0;  // d = |y| of the sphere centre in the sensor frame
  double offset_std_mm = 0.0;
  // The optics correction the circle was fitted with (corrected_inliers applies it).
  OpticsOptions optics;
  double grazing_bias_mm = 0.0;         // a of optics.h
  double grazing_bias_std_mm = 0.0;     // its 1-sigma when estimated from this profile
  bool grazing_bias_estimated = false;  // false: the sensor-class default (or no correction)

  bool ok() const { return status == ArcFitStatus::ok; }
  // The arc itself is trustworthy (ok, or only d is badly conditioned).
  bool arc_usable() const { return ok() || status == ArcFitStatus::offset_ill_conditioned; }
};

ArcFitResult fit_sphere_arc(const ArcFitProblem& problem);

// The inliers of `result` among `points_mm` (the points it was fitted to), with the range error
// the fit estimated removed: the points the circle was fitted to, and the ones the bundle uses.
std::vector<Eigen::Vector2d> corrected_inliers(const std::vector<Eigen::Vector2d>& points_mm,
                                               const ArcFitResult& result, double sphere_radius_mm);

const char* to_string(ArcFitStatus status);

}  // namespace handeye::calib
