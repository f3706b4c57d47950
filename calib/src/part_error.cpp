#include "part_error.h"

#include "so3.h"

#include "handeye/common/angles.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace handeye::calib {

Eigen::Matrix<double, 3, 6> flange_point_jacobian(const Eigen::Isometry3d& hand_eye, const Eigen::Vector3d& q) {
  Eigen::Matrix<double, 3, 6> jac;
  jac << -so3::skew(hand_eye.rotation() * q), Eigen::Matrix3d::Identity();
  return jac;
}

RobotRepeatability point_robot_noise(const RobotNoiseEstimate& noise) {
  RobotRepeatability robot = noise.used;
  robot.position_mm = std::max(robot.position_mm, noise.estimated.position_mm);
  robot.rotation_deg = std::max(robot.rotation_deg, noise.estimated.rotation_deg);
  return robot;
}

Eigen::Matrix3d robot_point_covariance(const Eigen::Vector3d& arm, const RobotRepeatability& robot) {
  // A rotation error w moves the point by w x arm: covariance w_var (|arm|^2 I - arm arm^T).
  const double w_var = std::pow(radians(robot.rotation_deg), 2), t_var = std::pow(robot.position_mm, 2);
  return w_var * (arm.squaredNorm() * Eigen::Matrix3d::Identity() - arm * arm.transpose()) +
         t_var * Eigen::Matrix3d::Identity();
}

Eigen::Matrix3d range_point_covariance(const Eigen::Vector3d& view, double range_noise_mm) {
  return range_noise_mm * range_noise_mm * view * view.transpose();
}

Eigen::Matrix3d larger_covariance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  // b v = lambda a v with V^T a V = I, V^T b V = Lambda: a = V^-T V^-1, b = V^-T Lambda V^-1, and
  // V^-T max(I, Lambda) V^-1 exceeds both by a positive semi-definite matrix.
  const Eigen::LLT<Eigen::Matrix3d> llt(a);
  if (llt.info() != Eigen::Success || a.trace() <= 0.0) return a + b;
  const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix3d> ges(b, a);
  if (ges.info() != Eigen::Success) return a + b;
  const Eigen::Matrix3d v_inv = ges.eigenvectors().inverse();
  const Eigen::Vector3d larger = ges.eigenvalues().cwiseMax(1.0);
  const Eigen::Matrix3d out = v_inv.transpose() * larger.asDiagonal() * v_inv;
  return 0.5 * (out + out.transpose());
}

namespace {

// P(|e| <= radius) for e with independent components of these variances: over the two smaller
// components by the midpoint rule (their normal densities, on [0, 6] sigma, by symmetry), the
// largest in closed form.
double ball_probability(const Eigen::Vector3d& variances, double radius) {
  constexpr int kNodes = 96;
  constexpr double kSpan = 6.0, kStep = kSpan / kNodes;
  const double r2 = radius * radius;
  double sum = 0.0, weights = 0.0;
  for (int i = 0; i < kNodes; ++i) {
    const double z1 = (i + 0.5) * kStep;
    const double w1 = std::exp(-0.5 * z1 * z1);
    const double rest1 = r2 - variances[0] * z1 * z1;
    for (int j = 0; j < kNodes; ++j) {
      const double z2 = (j + 0.5) * kStep;
      const double w = w1 * std::exp(-0.5 * z2 * z2);
      weights += w;
      const double rest = rest1 - variances[1] * z2 * z2;
      if (rest > 0.0) sum += w * std::erf(std::sqrt(rest / (2.0 * variances[2])));
    }
  }
  return sum / weights;
}

}  // namespace

double gaussian_ball_radius(const Eigen::Matrix3d& covariance, double probability) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(0.5 * (covariance + covariance.transpose()));
  const Eigen::Vector3d variances = es.eigenvalues().cwiseMax(0.0);  // ascending
  if (!(variances[2] > 0.0) || !std::isfinite(variances[2])) return 0.0;
  // |e| <= sqrt(largest) |z| and >= sqrt(largest) |z_3|: the radius lies between the 1-dof and
  // the 3-dof quantiles at the largest variance.
  const double sigma = std::sqrt(variances[2]);
  double lo = 0.0, hi = 4.0 * sigma;
  while (ball_probability(variances, hi) < probability) hi *= 2.0;
  for (int k = 0; k < 40 && hi - lo > 1e-6 * sigma; ++k) {
    const double mid = 0.5 * (lo + hi);
    (ball_probability(variances, mid) < probability ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

PartErrorBound part_error_of(const BundleProblem& bp, const BundleResult& solve, const CalibrationResult& r) {
  PartErrorBound out;
  if (!r.uncertainty.valid || !r.claimed.valid) return out;
  const RobotRepeatability robot = point_robot_noise(r.robot_noise);
  const double n = static_cast<double>(bp.poses.size());
  const double loo_scale = n > 1 ? n / (n - 1) : 1.0;  // a held-out pose's X is solved from one pose less
  double x_sum = 0, robot_sum = 0, sensor_sum = 0;
  std::size_t count = 0, covered = 0, held = 0;
  for (std::size_t i = 0; i < bp.poses.size(); ++i) {
    const auto& pose = bp.poses[i];
    const Eigen::Isometry3d sensor = pose.flange * solve.hand_eye;
    const Eigen::Vector3d view = sensor.rotation().col(2);
    const auto& held_out = r.jackknife.held_out_residuals_mm;
    const bool has_held_out = i < held_out.size() && held_out[i].size() == pose.points_mm.size();
    for (std::size_t j = 0; j < pose.points_mm.size(); ++j) {
      const Eigen::Vector3d q(pose.points_mm[j].x(), 0.0, pose.points_mm[j].y());
      const Eigen::Vector3d p = sensor * q;
      const Eigen::Vector3d nrm = (p - solve.sphere_centre_base).normalized();
      const Eigen::Vector3d nf = pose.flange.rotation().transpose() * nrm;  // the normal in the flange
      const Eigen::Vector3d s = solve.hand_eye * q;
      // d(distance to the sphere) / d(rotation of X, translation of X, sphere centre): the error
      // of the point relative to the sphere it measures, X and c solved together.
      Eigen::Matrix<double, 9, 1> jac;
      jac << (nf.transpose() * flange_point_jacobian(solve.hand_eye, q)).transpose(), -nrm;
      // Per point the larger of what the covariance and the jackknife predict (as the claim, per axis).
      const double x_var = std::max(jac.dot(solve.joint_covariance * jac),
                                    r.jackknife.valid ? jac.dot(r.jackknife.joint_covariance * jac) : 0.0);
      const Eigen::Vector3d arm = pose.flange.rotation() * s;
      const double r_var = nrm.dot(robot_point_covariance(arm, robot) * nrm);
      const double s_var = nrm.dot(range_point_covariance(view, solve.range_noise_mm) * nrm);
      x_sum += x_var, robot_sum += r_var, sensor_sum += s_var;
      ++count;
      if (has_held_out) {
        const double sigma = std::sqrt(loo_scale * x_var + r_var + s_var);
        covered += std::abs(held_out[i][j]) <= 1.96 * sigma ? 1 : 0;
        ++held;
      }
    }
  }
  if (count == 0) return out;
  const double m = static_cast<double>(count);
  out.valid = true;
  out.hand_eye_sigma_mm = std::sqrt(x_sum / m);
  out.robot_sigma_mm = std::sqrt(robot_sum / m);
  out.sensor_sigma_mm = std::sqrt(sensor_sum / m);
  out.bound_95_mm = 1.96 * std::sqrt((x_sum + robot_sum + sensor_sum) / m);
  out.held_out_points = held;
  out.held_out_coverage = held > 0 ? static_cast<double>(covered) / static_cast<double>(held) : 0.0;
  return out;
}

std::vector<WorkPointBound> work_point_bounds(const std::vector<WorkPoint>& points, const CalibrationResult& r) {
  std::vector<WorkPointBound> out;
  if (r.method != Method::bundle || !r.uncertainty.valid || !r.claimed.valid) return out;
  const RobotRepeatability robot = point_robot_noise(r.robot_noise);
  const Eigen::Vector3d view = r.hand_eye.rotation().col(2);  // the sensor's z in the flange
  const Eigen::Matrix3d sensor = range_point_covariance(view, r.range_noise_mm);
  for (const auto& wp : points) {
    WorkPointBound b;
    b.name = wp.name;
    b.sensor_mm = wp.sensor_mm;
    const Eigen::Vector3d q(wp.sensor_mm.x(), 0.0, wp.sensor_mm.y());
    b.flange_mm = r.hand_eye * q;
    const Eigen::Matrix<double, 3, 6> jac = flange_point_jacobian(r.hand_eye, q);
    const Eigen::Matrix3d from_covariance = jac * r.uncertainty.covariance * jac.transpose();
    b.hand_eye_covariance_mm2 =
        r.jackknife.valid
            ? larger_covariance(from_covariance,
                                jac * r.jackknife.joint_covariance.topLeftCorner<6, 6>() * jac.transpose())
            : from_covariance;
    const Eigen::Matrix3d from_robot = robot_point_covariance(b.flange_mm, robot);
    b.covariance_mm2 = b.hand_eye_covariance_mm2 + from_robot + sensor;
    b.hand_eye_sigma_mm = std::sqrt(b.hand_eye_covariance_mm2.trace());
    b.robot_sigma_mm = std::sqrt(from_robot.trace());
    b.sensor_sigma_mm = std::sqrt(sensor.trace());
    b.bound_95_mm = gaussian_ball_radius(b.covariance_mm2);
    b.hand_eye_bound_95_mm = gaussian_ball_radius(b.hand_eye_covariance_mm2);
    out.push_back(std::move(b));
  }
  return out;
}

}  // namespace handeye::calib
