#pragma once
// Leave-one-pose-out jackknife of X: every pose left out once, X solved again from the others
// (warm-started at the full solution), and the spread of those solutions scaled to a 1-sigma.
// It does not trust the noise model: when the robot's pose errors are larger or more structured
// than the priors say, the covariance's 1-sigma is too small and the jackknife shows it. The
// claim is the larger of the two per axis.
#include "handeye/calib/bundle_solver.h"
#include "handeye/calib/centres_solver.h"
#include "handeye/calib/uncertainty.h"

#include <array>
#include <cstddef>
#include <optional>
#include <string>

namespace handeye::calib {

struct JackknifeResult {
  bool valid = false;
  std::size_t solves = 0;  // leave-one-out solves that succeeded
  std::size_t failed = 0;
  // Order and frames as HandEyeUncertainty: rotation about flange x, y, z; translation x, y, z.
  std::array<double, 3> position_std_mm{0, 0, 0};
  std::array<double, 3> rotation_std_deg{0, 0, 0};
  std::string skipped;  // why not computed, when not
};

// The 1-sigma of X that verdicts and tolerances use: per group (position, rotation) the larger
// of the covariance's and the jackknife's, the jackknife's taken as the covariance's scaled by
// their ratio pooled over the group's three axes (rms of jackknife / covariance), and larger only
// beyond the disagreement ratio; the covariance alone when there is no jackknife, the jackknife
// alone when there is no covariance.
struct ClaimedUncertainty {
  bool valid = false;
  std::array<double, 3> position_std_mm{0, 0, 0};
  std::array<double, 3> rotation_std_deg{0, 0, 0};
  bool jackknife_larger = false;  // a pooled ratio above the disagreement ratio: that group scaled to it
  double position_ratio = 0.0;    // jackknife / covariance, pooled over the position axes
  double rotation_ratio = 0.0;
};

// Options of the bundle's leave-one-out solves: the robot noise fixed at the full solve's
// estimate (no second estimation), no covariance.
JackknifeResult jackknife_bundle(const BundleProblem& problem, const BundleResult& full);

// The centres method's leave-one-out solves, with every sign fixed at the full solution's.
JackknifeResult jackknife_centres(const CentresProblem& problem, const CentresResult& full);

// Jackknife standard deviations from the leave-one-out solutions of X.
JackknifeResult jackknife_spread(const Eigen::Isometry3d& full, const std::vector<Eigen::Isometry3d>& left_out,
                                 std::size_t failed);

ClaimedUncertainty claim_of(const HandEyeUncertainty& covariance, const JackknifeResult& jackknife,
                            double disagreement_ratio = 1.5);

// Sentences for the warnings: the pose noise the run shows when clearly (1.5x) above the stated
// repeatability, and the jackknife when it is larger than the covariance's 1-sigma.
std::optional<std::string> robot_noise_sentence(const RobotNoiseEstimate& noise);
std::optional<std::string> disagreement_sentence(const HandEyeUncertainty& covariance, const JackknifeResult& jackknife,
                                                 const ClaimedUncertainty& claim);

}  // namespace handeye::calib
