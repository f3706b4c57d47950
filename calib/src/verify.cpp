#include "handeye/calib/verify.h"
#include "handeye/calib/pose_structure.h"
#include "handeye/common/angles.h"

#include "handeye/calib/number_text.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace handeye::calib {

const char* to_string(VerifyStatus status) {
  switch (status) {
    case VerifyStatus::pass:
      return "pass";
    case VerifyStatus::fail:
      return "fail";
    case VerifyStatus::inconclusive:
      return "inconclusive";
    case VerifyStatus::implausible:
      return "implausible";
    case VerifyStatus::unsolvable:
      return "unsolvable";
  }
  return "unknown";
}

VerifyResult verify(const VerifyProblem& problem) {
  VerifyResult out;
  const double big_r = problem.sphere_radius_mm;
  BundleProblem bp;
  bp.sphere_radius_mm = big_r;
  bp.robot = problem.robot;
  bp.initial_hand_eye = problem.hand_eye;
  bp.initial_sphere_centre = problem.sphere_centre_base;
  std::vector<std::size_t> in_bundle;
  double sum2 = 0.0;
  for (std::size_t i = 0; i < problem.poses.size(); ++i) {
    const DatasetPose& pose = problem.poses[i];
    out.fits.push_back(fit_of(pose, big_r, problem.arc));
    const std::vector<Eigen::Vector2d> points = arc_points(pose, out.fits.back());
    if (points.empty()) {
      out.stored_pose_rms_mm.emplace_back();
      continue;
    }
    const Eigen::Isometry3d sensor = pose.flange * problem.hand_eye;
    double pose_sum2 = 0.0;
    for (const auto& q : points) {
      const double r = (sensor * Eigen::Vector3d(q.x(), 0.0, q.y()) - problem.sphere_centre_base).norm() - big_r;
      pose_sum2 += r * r;
      out.stored_residual_max_mm = std::max(out.stored_residual_max_mm, std::abs(r));
    }
    sum2 += pose_sum2;
    out.points += points.size();
    out.stored_pose_rms_mm.push_back(std::sqrt(pose_sum2 / static_cast<double>(points.size())));
    bp.poses.push_back({pose.flange, points});
    in_bundle.push_back(i);
  }
  out.stored_residual_rms_mm = out.points > 0 ? std::sqrt(sum2 / static_cast<double>(out.points)) : 0.0;
  if (in_bundle.size() < 3) {
    out.reason = std::to_string(in_bundle.size()) + " poses show the sphere's arc, need at least 3 to re-solve X";
    return out;
  }
  const BundleResult solved = solve_bundle(bp);
  if (!solved.ok) {
    out.reason = "X could not be re-solved: " + solved.reason;
    return out;
  }
  if (!solved.converged) {
    out.reason = "the re-solve of X stopped before converging: look for a recorded pose the robot did not reach";
    return out;
  }
  out.resolved = true;
  out.hand_eye = solved.hand_eye;
  out.sphere_centre_base = solved.sphere_centre_base;
  out.uncertainty = solved.uncertainty;
  out.robot_noise = solved.robot_noise;
  out.pose_structure = solved.pose_structure;
  out.structured_error = solved.structured;
  if (problem.jackknife) out.jackknife = jackknife_bundle(bp, solved);
  out.claimed = claim_of(out.uncertainty, out.jackknife);
  if (const auto sentence = robot_noise_sentence(out.robot_noise)) out.warnings.push_back(*sentence);
  if (out.pose_structure.structured)
    out.warnings.push_back(pose_structure_sentence(out.pose_structure, solved.structured.applied));
  if (const auto sentence = disagreement_sentence(out.uncertainty, out.jackknife, out.claimed)) {
    out.warnings.push_back(*sentence);
  }
  out.drift_translation_mm = solved.hand_eye.translation() - problem.hand_eye.translation();
  out.drift_rotation_deg =
      degrees(Eigen::AngleAxisd(problem.hand_eye.rotation().transpose() * solved.hand_eye.rotation()).angle());
  out.sphere_shift_mm = (solved.sphere_centre_base - problem.sphere_centre_base).norm();

  // The gate, on the re-solved model.
  PlausibilityProblem pp;
  pp.hand_eye = solved.hand_eye;
  pp.robot.position_mm = std::min(solved.robot_noise.used.position_mm,
                                  std::max(problem.robot_noise_limit.position_mm, problem.robot.position_mm));
  pp.robot.rotation_deg = std::min(solved.robot_noise.used.rotation_deg,
                                   std::max(problem.robot_noise_limit.rotation_deg, problem.robot.rotation_deg));
  pp.ratio_limit = problem.plausibility_ratio;
  for (std::size_t k = 0; k < in_bundle.size(); ++k) {
    const std::size_t i = in_bundle[k];
    const PoseFit& fit = out.fits[i];
    std::optional<double> centre;
    if (fit.centre_usable()) {
      const Eigen::Isometry3d sensor = problem.poses[i].flange * solved.hand_eye;
      const double y = (sensor.inverse() * solved.sphere_centre_base).y() >= 0 ? fit.arc.offset_mm : -fit.arc.offset_mm;
      centre = (sensor * Eigen::Vector3d(fit.arc.circle.centre.x(), y, fit.arc.circle.centre.y()) -
                solved.sphere_centre_base)
                   .norm();
    }
    pp.poses.push_back({problem.poses[i].flange, fit, solved.pose_rms_mm[k], centre});
  }
  out.plausibility = check_plausibility(pp);
  if (!out.plausibility.plausible) {
    out.status = VerifyStatus::implausible;
    out.reason = out.plausibility.reason;
    return out;
  }
  const Tolerance& tol = problem.tolerance;
  if (out.sphere_shift_mm > tol.position_mm) {
    out.warnings.push_back("the sphere centre moved by " + fixed_text(out.sphere_shift_mm) +
                           " mm since the calibration (X is judged with the sphere re-solved)");
  }
  const auto& u = out.claimed;
  if (u.valid && !is_an_uncertainty(u)) {
    out.status = VerifyStatus::unsolvable;
    out.reason =
        "the re-solved X's claimed 1-sigma is zero or not finite: nothing says how well the new poses "
        "determine it";
    return out;
  }
  const double pos_std = std::max({u.position_std_mm[0], u.position_std_mm[1], u.position_std_mm[2]});
  const double rot_std = std::max({u.rotation_std_deg[0], u.rotation_std_deg[1], u.rotation_std_deg[2]});
  out.drift_std_mm = std::hypot(pos_std, problem.stored_position_std_mm);
  out.drift_std_deg = std::hypot(rot_std, problem.stored_rotation_std_deg);
  const std::string drift = "X drifted " + fixed_text(out.drift_translation_mm.norm()) + " mm, " +
                            fixed_text(out.drift_rotation_deg) + " deg (tolerance " + fixed_text(tol.position_mm) +
                            " mm, " + fixed_text(tol.rotation_deg) + " deg)";
  if (!u.valid || pos_std > tol.position_mm || rot_std > tol.rotation_deg) {
    out.status = VerifyStatus::inconclusive;
    out.reason = drift + ", but the new poses determine X only to " + fixed_text(pos_std) + " mm, " +
                 fixed_text(rot_std) +
                 " deg (claimed 1-sigma, largest per axis): verify with more or better spread poses";
    return out;
  }
  const double pos_over = out.drift_translation_mm.norm() - tol.position_mm;
  const double rot_over = out.drift_rotation_deg - tol.rotation_deg;
  if (pos_over > kVerifyFailSigmas * out.drift_std_mm || rot_over > kVerifyFailSigmas * out.drift_std_deg) {
    out.status = VerifyStatus::fail;
    out.reason = drift + ": recalibrate";
    return out;
  }
  if (pos_over > 0.0 || rot_over > 0.0) {
    out.status = VerifyStatus::inconclusive;
    out.reason = drift + ", beyond the tolerance by less than " + fixed_text(kVerifyFailSigmas, 0) +
                 " sigma of the drift's own noise (" + fixed_text(out.drift_std_mm) + " mm, " +
                 fixed_text(out.drift_std_deg) +
                 " deg, the new and the accepted X's claimed 1-sigma combined): verify again, or with more poses";
    return out;
  }
  out.status = VerifyStatus::pass;
  return out;
}

}  // namespace handeye::calib
