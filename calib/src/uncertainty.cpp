#include "handeye/calib/uncertainty.h"
#include "handeye/common/angles.h"

#include <cmath>
#include <numbers>

namespace handeye::calib {

HandEyeUncertainty describe_uncertainty(const Eigen::Matrix<double, 6, 6>& covariance) {
  static const char* const kNames[6] = {"rotation x",    "rotation y",    "rotation z",
                                        "translation x", "translation y", "translation z"};
  HandEyeUncertainty u;
  u.covariance = covariance;
  u.valid = covariance.allFinite();
  if (!u.valid) return u;
  for (int k = 0; k < 3; ++k) {
    u.rotation_std_deg[k] = degrees(std::sqrt(std::max(covariance(k, k), 0.0)));
    u.position_std_mm[k] = std::sqrt(std::max(covariance(k + 3, k + 3), 0.0));
  }
  for (int a = 0; a < 6; ++a) {
    for (int b = a + 1; b < 6; ++b) {
      const double denom = std::sqrt(covariance(a, a) * covariance(b, b));
      if (denom <= 0.0) continue;
      const double rho = covariance(a, b) / denom;
      if (std::abs(rho) > std::abs(u.max_correlation)) {
        u.max_correlation = rho;
        u.max_correlation_between = std::string(kNames[a]) + " / " + kNames[b];
      }
    }
  }
  return u;
}

}  // namespace handeye::calib
