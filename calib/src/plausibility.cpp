#include "handeye/calib/plausibility.h"
#include "handeye/common/angles.h"

#include "handeye/calib/number_text.h"
#include "robust_stats.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace handeye::calib {
namespace {

constexpr double kGivenCentreSigmaMm = 0.02;  // per component, for a centre given without a fit

double robot_variance(const RobotRepeatability& robot, double lever_mm) {
  const double rot = radians(robot.rotation_deg);
  return robot.position_mm * robot.position_mm + rot * rot * lever_mm * lever_mm;
}

Eigen::Vector3d flange_point(const Eigen::Isometry3d& x, const std::optional<PoseFit>& fit) {
  const Eigen::Vector2d c = fit ? fit->arc.circle.centre : Eigen::Vector2d::Zero();
  return x * Eigen::Vector3d(c.x(), 0.0, c.y());
}

}  // namespace

double predicted_centre_sigma_mm(const std::optional<PoseFit>& fit, const Eigen::Vector3d& centre_flange_mm,
                                 const RobotRepeatability& robot) {
  double sensor = 3.0 * kGivenCentreSigmaMm * kGivenCentreSigmaMm;  // trace, 3 components
  if (fit && fit->centre_usable()) {
    const auto& a = fit->arc;
    sensor = std::max(a.covariance(0, 0), 0.0) + std::max(a.covariance(1, 1), 0.0) + a.offset_std_mm * a.offset_std_mm;
  }
  // Robot: position per axis (3 components), rotation per axis moves the centre across the lever
  // (2 of 3 components).
  const double rot = radians(robot.rotation_deg);
  const double lever = centre_flange_mm.norm();
  const double total = sensor + 3.0 * robot.position_mm * robot.position_mm + 2.0 * rot * rot * lever * lever;
  return std::sqrt(total / 3.0);
}

PlausibilityCheck check_plausibility(const PlausibilityProblem& problem) {
  PlausibilityCheck out;
  std::vector<double> res_pred, res_obs, res_ratio, cen_pred, cen_obs, cen_ratio, cen_sigma;
  for (const auto& pose : problem.poses) {
    const Eigen::Vector3d lever = flange_point(problem.hand_eye, pose.fit);
    if (pose.residual_rms_mm && pose.fit && pose.fit->usable()) {
      const double predicted =
          std::sqrt(pose.fit->arc.rms_mm * pose.fit->arc.rms_mm + robot_variance(problem.robot, lever.norm()));
      res_pred.push_back(predicted);
      res_obs.push_back(*pose.residual_rms_mm);
      res_ratio.push_back(*pose.residual_rms_mm / std::max(predicted, 1e-6));
    }
    if (pose.centre_distance_mm) {
      const double sigma = predicted_centre_sigma_mm(pose.fit, lever, problem.robot);
      const double predicted = std::sqrt(3.0) * sigma;  // 3D rms
      cen_sigma.push_back(sigma);
      cen_pred.push_back(predicted);
      cen_obs.push_back(*pose.centre_distance_mm);
      cen_ratio.push_back(*pose.centre_distance_mm / std::max(predicted, 1e-6));
    }
  }
  out.residual_predicted_mm = median(res_pred);
  out.residual_observed_mm = median(res_obs);
  out.residual_ratio = median(res_ratio);
  out.centre_predicted_mm = median(cen_pred);
  out.centre_observed_mm = median(cen_obs);
  out.centre_ratio = median(cen_ratio);
  out.centre_sigma_mm = median(cen_sigma);
  const bool residuals_bad = out.residual_ratio > problem.ratio_limit;
  const bool centres_bad = out.centre_ratio > problem.ratio_limit;
  out.plausible = !residuals_bad && !centres_bad;
  if (!out.plausible) {
    std::string s = "the solution does not fit the noise model: ";
    if (residuals_bad) {
      s += "point residuals " + fixed_text(out.residual_observed_mm, 4) + " mm (median pose rms) against " +
           fixed_text(out.residual_predicted_mm, 4) + " mm predicted (" + fixed_text(out.residual_ratio, 1) + "x)";
    }
    if (centres_bad) {
      if (residuals_bad) s += ", ";
      s += "centre consistency " + fixed_text(out.centre_observed_mm) + " mm (median) against " +
           fixed_text(out.centre_predicted_mm) + " mm predicted (" + fixed_text(out.centre_ratio, 1) + "x)";
    }
    out.reason = s;
  }
  return out;
}

}  // namespace handeye::calib
