#pragma once
// The sensor's optics: a line laser reads a surface seen obliquely too far along its range axis.
// On a real 12.7 mm ball (tests/calib/data) the points beyond about 60 deg of incidence (the
// angle between the sphere normal and the view direction, the sensor's -z) read outward by up to
// half a millimetre; trimming them, as the arc fit once did, still leaves the bias of the band
// below the trim in the circle radius and so in the cut offset d = sqrt(R^2 - r^2).
//
// The model: the outward error along the normal grows as a * s^2, s = (theta - onset) / (90 deg
// - onset) clamped to [0, 1], read along the range axis as a * s^2 / cos(theta). a is estimated
// per profile where the profile's grazing points make it observable, else the sensor-class
// default. theta is the incidence of the point as read (the correction needs no iteration; near
// grazing, where the error moves the point by millimetres along z, an iteration on the corrected
// point's own incidence would not converge). The arc fit and the bundle see the same corrected
// points (corrected_point).
#include "handeye/calib/circle_fit.h"

#include <Eigen/Core>

namespace handeye::calib {

// A range error e moves a point by e * n_z along the sphere normal, so a radial residual over n_z
// has the range noise's variance; the bundle and the plan's information weigh the residuals that
// way, and clamp n_z at this floor near grazing.
constexpr double kMinIncidenceCos = 0.25;

struct OpticsOptions {
  bool correct = false;                 // off by default: on the real ball it predicts held-out poses worse
  double onset_deg = 55.0;              // below this incidence the range reads true
  double default_bias_mm = 0.5;         // a for a line-laser profiler (the real ball's estimate)
  double max_incidence_deg = 85.0;      // beyond this the reading is not used at all
  std::size_t min_grazing_points = 20;  // beyond the onset, to estimate a from the profile
  double max_bias_std_mm = 0.1;         // a's 1-sigma above this: the default is used
};

// cos(theta) of a point of the laser plane on the sphere whose cut is `circle`.
double incidence_cos(const Eigen::Vector2d& point, const Circle& circle, double sphere_radius_mm);

// The range-axis (z) reading error at this incidence for the bias a (mm along the normal at 90 deg).
double range_bias_mm(double cos_incidence, double bias_mm, const OpticsOptions& options);

// The point with its range error removed (unchanged when the options do not correct).
Eigen::Vector2d corrected_point(const Eigen::Vector2d& point, const Circle& circle, double sphere_radius_mm,
                                double bias_mm, const OpticsOptions& options);

}  // namespace handeye::calib
