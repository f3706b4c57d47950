#include "handeye/calib/jackknife.h"
#include "handeye/common/angles.h"

#include "handeye/calib/number_text.h"
#include "so3.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace handeye::calib {
namespace {
// Fewer poses leave too few to solve from (the centres seed needs 5), and the spread of a
// handful of solutions says little.
constexpr std::size_t kMinPoses = 6;

double max_of(const std::array<double, 3>& v) {
  return std::max({v[0], v[1], v[2]});
}

std::string noise_text(const RobotRepeatability& r) {
  return fixed_text(r.position_mm, 3) + " mm, " + fixed_text(r.rotation_deg, 3) + " deg";
}

}  // namespace

// In words, when the pose noise the run shows is clearly above the stated repeatability.
std::optional<std::string> robot_noise_sentence(const RobotNoiseEstimate& noise) {
  constexpr double kSayAbove = 1.5;
  if (!noise.ran) return std::nullopt;
  const bool pos = noise.stated.position_mm > 0 && noise.used.position_mm > kSayAbove * noise.stated.position_mm;
  const bool rot = noise.stated.rotation_deg > 0 && noise.used.rotation_deg > kSayAbove * noise.stated.rotation_deg;
  if (!pos && !rot) return std::nullopt;
  return "the robot's pose errors are larger than its repeatability: about " + noise_text(noise.used) + " (stated " +
         noise_text(noise.stated) + "), estimated from the run; the 1-sigma of X uses the estimate";
}

// In words, when leaving poses out moves X more than the covariance predicts.
std::optional<std::string> disagreement_sentence(const HandEyeUncertainty& cov, const JackknifeResult& jack,
                                                 const ClaimedUncertainty& claim) {
  if (!claim.jackknife_larger) return std::nullopt;
  return "leaving one pose out moves X by up to " + fixed_text(max_of(jack.position_std_mm)) + " mm, " +
         fixed_text(max_of(jack.rotation_std_deg)) + " deg (jackknife 1-sigma, largest per axis), " +
         fixed_text(std::max(claim.position_ratio, claim.rotation_ratio), 1) + "x what the covariance predicts (" +
         fixed_text(max_of(cov.position_std_mm)) + " mm, " + fixed_text(max_of(cov.rotation_std_deg)) +
         " deg): the poses disagree more than the noise model says (robot errors that depend on the pose, "
         "or a sphere that moved); the claimed 1-sigma is scaled up to the jackknife's";
}

JackknifeResult jackknife_spread(const Eigen::Isometry3d& full, const std::vector<Eigen::Isometry3d>& left_out,
                                 std::size_t failed) {
  JackknifeResult out;
  out.solves = left_out.size();
  out.failed = failed;
  if (left_out.size() < 3) {
    out.skipped = "fewer than 3 leave-one-out solves succeeded";
    return out;
  }
  // Deviations in the covariance's tangent: X_i = exp(phi) X, t_i - t.
  std::vector<Eigen::Matrix<double, 6, 1>> d;
  Eigen::Matrix<double, 6, 1> mean = Eigen::Matrix<double, 6, 1>::Zero();
  for (const auto& x : left_out) {
    Eigen::Matrix<double, 6, 1> v;
    v.head<3>() = so3::log(x.rotation() * full.rotation().transpose());
    v.tail<3>() = x.translation() - full.translation();
    d.push_back(v);
    mean += v;
  }
  const double n = static_cast<double>(d.size());
  mean /= n;
  Eigen::Matrix<double, 6, 1> sq = Eigen::Matrix<double, 6, 1>::Zero();
  for (const auto& v : d) sq += (v - mean).cwiseAbs2();
  const Eigen::Matrix<double, 6, 1> var = (n - 1.0) / n * sq;
  for (int k = 0; k < 3; ++k) {
    out.rotation_std_deg[k] = degrees(std::sqrt(var(k)));
    out.position_std_mm[k] = std::sqrt(var(k + 3));
  }
  out.valid = true;
  return out;
}

JackknifeResult jackknife_bundle(const BundleProblem& problem, const BundleResult& full) {
  BundleProblem loo;
  loo.sphere_radius_mm = full.sphere_radius_mm;
  loo.fit_radius = problem.fit_radius;
  loo.robot = full.robot_noise.used;
  loo.estimate_robot_noise = false;
  loo.initial_hand_eye = full.hand_eye;
  loo.initial_sphere_centre = full.sphere_centre_base;
  loo.huber_sigmas = problem.huber_sigmas;
  loo.compute_covariance = false;
  loo.given_range_noise_mm = full.range_noise_mm;
  loo.max_iterations = problem.max_iterations;
  if (full.structured.applied) loo.given_structure = full.structured;
  std::size_t with_points = 0;
  for (const auto& p : problem.poses) with_points += p.points_mm.empty() ? 0 : 1;
  if (with_points < kMinPoses) {
    JackknifeResult out;
    out.skipped = "fewer than " + std::to_string(kMinPoses) + " poses";
    return out;
  }
  std::vector<Eigen::Isometry3d> solutions;
  std::size_t failed = 0;
  for (std::size_t left = 0; left < problem.poses.size(); ++left) {
    if (problem.poses[left].points_mm.empty()) continue;
    loo.poses.clear();
    loo.initial_corrections.clear();
    for (std::size_t i = 0; i < problem.poses.size(); ++i) {
      if (i == left) continue;
      loo.poses.push_back(problem.poses[i]);
      if (full.pose_corrections.size() == problem.poses.size())
        loo.initial_corrections.push_back(full.pose_corrections[i]);
    }
    const BundleResult r = solve_bundle(loo);
    if (r.ok)
      solutions.push_back(r.hand_eye);
    else
      ++failed;
  }
  return jackknife_spread(full.hand_eye, solutions, failed);
}

JackknifeResult jackknife_centres(const CentresProblem& problem, const CentresResult& full) {
  if (full.signs.signs.size() != problem.observations.size() || problem.observations.size() < kMinPoses) {
    JackknifeResult out;
    out.skipped = "no sign per observation, or too few to leave one out";
    return out;
  }
  std::vector<Eigen::Isometry3d> solutions;
  std::size_t failed = 0;
  CentresProblem loo = problem;
  for (std::size_t left = 0; left < problem.observations.size(); ++left) {
    loo.observations.clear();
    for (std::size_t i = 0; i < problem.observations.size(); ++i) {
      if (i == left) continue;
      CentreObservation o = problem.observations[i];
      o.y_sign = full.signs.signs[i];
      loo.observations.push_back(o);
    }
    const CentresResult r = solve_from_centres(loo);
    if (r.ok)
      solutions.push_back(r.hand_eye);
    else
      ++failed;
  }
  return jackknife_spread(full.hand_eye, solutions, failed);
}

ClaimedUncertainty claim_of(const HandEyeUncertainty& covariance, const JackknifeResult& jackknife,
                            double disagreement_ratio) {
  ClaimedUncertainty c;
  c.valid = covariance.valid || jackknife.valid;
  if (!covariance.valid || !jackknife.valid) {
    c.position_std_mm = covariance.valid ? covariance.position_std_mm : jackknife.position_std_mm;
    c.rotation_std_deg = covariance.valid ? covariance.rotation_std_deg : jackknife.rotation_std_deg;
    return c;
  }
  // The jackknife's variance over the covariance's, pooled over the three axes of a group: a
  // per-axis jackknife of 15 poses is uncertain by about 40 %, and the larger of two noisy
  // figures axis by axis claims too much when the noise model is right.
  const auto pooled_ratio = [](const std::array<double, 3>& cov, const std::array<double, 3>& jack) {
    double sum = 0.0;
    int count = 0;
    for (int k = 0; k < 3; ++k) {
      if (cov[k] <= 0.0) continue;
      sum += (jack[k] * jack[k]) / (cov[k] * cov[k]);
      ++count;
    }
    return count > 0 ? std::sqrt(sum / count) : 0.0;
  };
  c.position_ratio = pooled_ratio(covariance.position_std_mm, jackknife.position_std_mm);
  c.rotation_ratio = pooled_ratio(covariance.rotation_std_deg, jackknife.rotation_std_deg);
  // The jackknife is larger when its pooled ratio exceeds the disagreement ratio: below it, the
  // two agree within the jackknife's own noise and its upward bias (Efron-Stein: a
  // leave-one-out variance overestimates, by about 15-25 % in rotation on 15 poses).
  const double pos_scale = c.position_ratio > disagreement_ratio ? c.position_ratio : 1.0;
  const double rot_scale = c.rotation_ratio > disagreement_ratio ? c.rotation_ratio : 1.0;
  for (int k = 0; k < 3; ++k) {
    c.position_std_mm[k] = covariance.position_std_mm[k] * pos_scale;
    c.rotation_std_deg[k] = covariance.rotation_std_deg[k] * rot_scale;
  }
  c.jackknife_larger = pos_scale > 1.0 || rot_scale > 1.0;
  return c;
}

}  // namespace handeye::calib
