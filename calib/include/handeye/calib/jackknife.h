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
#include <vector>

namespace handeye::calib {

struct JackknifeResult {
  bool valid = false;
  std::size_t solves = 0;  // leave-one-out solves that succeeded
  std::size_t failed = 0;
  // Order and frames as HandEyeUncertainty: rotation about flange x, y, z; translation x, y, z.
  std::array<double, 3> position_std_mm{0, 0, 0};
  std::array<double, 3> rotation_std_deg{0, 0, 0};
  // The jackknife covariance ((n-1)/n sum of outer products about the mean) of X in the same
  // tangent and, after it, of the sphere centre (mm): bundle only.
  Eigen::Matrix<double, 9, 9> joint_covariance = Eigen::Matrix<double, 9, 9>::Zero();
  std::string skipped;  // why not computed, when not
  // Held-out prediction (bundle only): each left-out pose's inlier points against the sphere of
  // the solve without it, by their distance to it (mm), one list per pose (empty when that solve
  // failed or the pose had no points). What the model choice compares.
  std::vector<std::vector<double>> held_out_residuals_mm;
  double held_out_rms_mm = 0.0;  // over every held-out point
  std::size_t held_out_points = 0;
};

// The 1-sigma of X that verdicts and tolerances use: per group (position, rotation) the
// covariance's, scaled by the group's pooled ratio (rms of jackknife / covariance over its three
// axes) when that exceeds the disagreement ratio, and in such a group per axis the jackknife's
// wherever it exceeds that axis's covariance by more than the disagreement ratio, so no axis of a
// group the jackknife shows the noise model wrong for is claimed more than that ratio short of its
// jackknife. The covariance alone when there is
// no jackknife, the jackknife alone when there is no covariance.
struct ClaimedUncertainty {
  bool valid = false;
  std::array<double, 3> position_std_mm{0, 0, 0};
  std::array<double, 3> rotation_std_deg{0, 0, 0};
  bool jackknife_larger = false;  // a pooled ratio above the disagreement ratio: that group scaled to it
  int axes_from_jackknife = 0;    // axes claimed at their own jackknife's 1-sigma (beyond the group's scaling)
  double position_ratio = 0.0;    // jackknife / covariance, pooled over the position axes
  double rotation_ratio = 0.0;
};

// The bundle's leave-one-out solves, warm-started at the full solution (X, c, the corrections,
// the range noise), no covariance: they estimate the robot noise as the full solve did (started
// at its estimate), or take the full solve's structured model as given. Two threads.
JackknifeResult jackknife_bundle(const BundleProblem& problem, const BundleResult& full);

// The centres method's leave-one-out solves, with every sign fixed at the full solution's.
JackknifeResult jackknife_centres(const CentresProblem& problem, const CentresResult& full);

// Jackknife standard deviations from the leave-one-out solutions of X.
JackknifeResult jackknife_spread(const Eigen::Isometry3d& full, const std::vector<Eigen::Isometry3d>& left_out,
                                 std::size_t failed);

ClaimedUncertainty claim_of(const HandEyeUncertainty& covariance, const JackknifeResult& jackknife,
                            double disagreement_ratio = 1.5);

// A claim to hand out: valid, every 1-sigma finite and above zero. A claim of zero says X is
// perfect, which no measurement is: it comes from a solve that did not converge or a number out
// of range, and is refused wherever it would be used.
bool is_an_uncertainty(const ClaimedUncertainty& claim);

// Sentences for the warnings: the pose noise the run shows when clearly (1.5x) above the stated
// repeatability, and the jackknife when it is larger than the covariance's 1-sigma.
std::optional<std::string> robot_noise_sentence(const RobotNoiseEstimate& noise);
std::optional<std::string> disagreement_sentence(const HandEyeUncertainty& covariance, const JackknifeResult& jackknife,
                                                 const ClaimedUncertainty& claim);

}  // namespace handeye::calib
