#pragma once
// The 1-sigma of a hand-eye transform from its covariance, in named units.
#include <Eigen/Core>

#include <array>
#include <string>

namespace handeye::calib {

// Robot repeatability of the reported flange pose (1-sigma per axis).
struct RobotRepeatability {
  double position_mm = 0.01;
  double rotation_deg = 0.005;
};

struct HandEyeUncertainty {
  // Order: rotation about flange x, y, z (rad, X <- exp(phi) X), then translation x, y, z (mm).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  std::array<double, 3> position_std_mm{0, 0, 0};
  std::array<double, 3> rotation_std_deg{0, 0, 0};
  double max_correlation = 0.0;         // largest |correlation| between two of the six
  std::string max_correlation_between;  // e.g. "rotation y / translation x"
  bool valid = false;
};

HandEyeUncertainty describe_uncertainty(const Eigen::Matrix<double, 6, 6>& covariance);

}  // namespace handeye::calib
