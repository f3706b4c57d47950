#pragma once
// Circle fits in the laser plane (sensor x-z). The algebraic "Hyper" fit (Al-Sharadqah and
// Chernov 2009) has no essential bias on short arcs, unlike Kasa's; it seeds the geometric
// (orthogonal distance) fit, whose covariance gives the 1-sigma of centre and radius.
#include <Eigen/Core>

#include <optional>
#include <span>

namespace handeye::calib {

struct Circle {
  Eigen::Vector2d centre{0.0, 0.0};  // (x, z), mm
  double radius = 0.0;               // mm
};

// Nullopt for fewer than 3 points or (nearly) collinear points.
std::optional<Circle> hyper_circle_fit(std::span<const Eigen::Vector2d> points);

// Kasa's fit, kept only so that tests can show the bias that the Hyper fit avoids.
std::optional<Circle> kasa_circle_fit(std::span<const Eigen::Vector2d> points);

struct GeometricCircleFit {
  Circle circle;
  double rms = 0.0;            // orthogonal distance, mm
  Eigen::Matrix3d covariance;  // of (xc, zc, r), scaled by the residual variance
  bool converged = false;
};

// Gauss-Newton with step control on sum (|p - c| - r)^2 from `start`.
std::optional<GeometricCircleFit> geometric_circle_fit(std::span<const Eigen::Vector2d> points, const Circle& start);

}  // namespace handeye::calib
