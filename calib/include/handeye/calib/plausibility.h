#pragma once
// The plausibility gate: are the residuals of a solution what the noise model predicts? The
// model: each pose's arc fit (its rms and the 1-sigma of its circle and offset, i.e. the range
// noise as the profile shows it) and the robot's repeatability at the pose's lever arm. A solve
// whose point residuals or centre consistency are many times larger than predicted is not a
// solution with a large error bar: the data do not fit the model (a wrong convention, a wrong
// radius, a moved sphere), and the X found must not be used.
#include "handeye/calib/pose_fit.h"
#include "handeye/calib/uncertainty.h"

#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace handeye::calib {

// The largest 1-sigma per axis of X that is accepted (also the verify tolerance on drift).
// Default: a point 100 mm from the sensor (the Gocator 2340's field of view) then moves by at
// most about 0.1 + 0.17 mm, below the robot's absolute accuracy; see docs/calibration.md.
struct Tolerance {
  double position_mm = 0.1;
  double rotation_deg = 0.1;
};

struct PoseEvidence {
  Eigen::Isometry3d flange = Eigen::Isometry3d::Identity();  // as reported
  std::optional<PoseFit> fit;                                // the pose's arc, when it had profiles
  std::optional<double> residual_rms_mm;                     // its arc points against the solved sphere
  std::optional<double> centre_distance_mm;                  // |B X p - c|
};

struct PlausibilityProblem {
  std::vector<PoseEvidence> poses;
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();
  RobotRepeatability robot;
  double ratio_limit = 5.0;  // observed / predicted above this: implausible
};

struct PlausibilityCheck {
  bool plausible = true;
  // Medians over the poses (one bad pose is an outlier, not a wrong model).
  double residual_predicted_mm = 0.0;
  double residual_observed_mm = 0.0;
  double residual_ratio = 0.0;  // median of observed / predicted per pose; about 1 when the model fits
  double centre_predicted_mm = 0.0;
  double centre_observed_mm = 0.0;
  double centre_ratio = 0.0;
  double centre_sigma_mm = 0.0;  // predicted 1-sigma per component of B_i X p_i - c
  std::string reason;            // the figures, when not plausible
};

PlausibilityCheck check_plausibility(const PlausibilityProblem& problem);

// Predicted 1-sigma per component of B X p - c for one pose (the arc fit's centre and offset
// 1-sigma, or 0.02 mm for a centre given without a fit, and the robot at the lever |X p|).
double predicted_centre_sigma_mm(const std::optional<PoseFit>& fit, const Eigen::Vector3d& centre_flange_mm,
                                 const RobotRepeatability& robot);

}  // namespace handeye::calib
