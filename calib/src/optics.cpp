#include "handeye/calib/optics.h"

#include "handeye/common/angles.h"

#include <algorithm>
#include <cmath>

namespace handeye::calib {

double incidence_cos(const Eigen::Vector2d& point, const Circle& circle, double sphere_radius_mm) {
  return std::clamp((point.y() - circle.centre.y()) / sphere_radius_mm, 0.0, 1.0);
}

double range_bias_mm(double cos_incidence, double bias_mm, const OpticsOptions& options) {
  const double cos_max = std::cos(options.max_incidence_deg / kDegPerRad);
  const double c = std::max(cos_incidence, cos_max);
  const double theta_deg = std::acos(c) * kDegPerRad;
  const double s = std::clamp((theta_deg - options.onset_deg) / (90.0 - options.onset_deg), 0.0, 1.0);
  return bias_mm * s * s / c;
}

Eigen::Vector2d corrected_point(const Eigen::Vector2d& point, const Circle& circle, double sphere_radius_mm,
                                double bias_mm, const OpticsOptions& options) {
  if (!options.correct) return point;
  const double c = incidence_cos(point, circle, sphere_radius_mm);
  return {point.x(), point.y() - range_bias_mm(c, bias_mm, options)};
}

}  // namespace handeye::calib
