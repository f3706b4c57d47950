#include "handeye/calib/circle_fit.h"

#include <Eigen/Dense>

#include <cmath>

namespace handeye::calib {
namespace {

struct Moments {
  Eigen::Vector2d mean{0.0, 0.0};
  double xx = 0, yy = 0, xy = 0, xz = 0, yz = 0, zz = 0;  // z = x^2 + y^2 of centred data
};

Moments centred_moments(std::span<const Eigen::Vector2d> points) {
  Moments m;
  for (const auto& p : points) m.mean += p;
  m.mean /= static_cast<double>(points.size());
  for (const auto& p : points) {
    const double x = p.x() - m.mean.x();
    const double y = p.y() - m.mean.y();
    const double z = x * x + y * y;
    m.xx += x * x;
    m.yy += y * y;
    m.xy += x * y;
    m.xz += x * z;
    m.yz += y * z;
    m.zz += z * z;
  }
  const double n = static_cast<double>(points.size());
  m.xx /= n;
  m.yy /= n;
  m.xy /= n;
  m.xz /= n;
  m.yz /= n;
  m.zz /= n;
  return m;
}

}  // namespace

std::optional<Circle> hyper_circle_fit(std::span<const Eigen::Vector2d> points) {
  if (points.size() < 3) return std::nullopt;
  const Moments m = centred_moments(points);
  const double mz = m.xx + m.yy;
  const double cov_xy = m.xx * m.yy - m.xy * m.xy;
  const double var_z = m.zz - mz * mz;
  const double a2 = 4.0 * cov_xy - 3.0 * mz * mz - m.zz;
  const double a1 = var_z * mz + 4.0 * cov_xy * mz - m.xz * m.xz - m.yz * m.yz;
  const double a0 = m.xz * (m.xz * m.yy - m.yz * m.xy) + m.yz * (m.yz * m.xx - m.xz * m.xy) - var_z * cov_xy;
  // Newton's method on the characteristic polynomial, from 0 toward its smallest root.
  double x = 0.0;
  double y = a0;
  for (int iter = 0; iter < 99; ++iter) {
    const double dy = a1 + x * (2.0 * a2 + 16.0 * x * x);
    if (dy == 0.0) break;
    const double x_new = x - y / dy;
    if (x_new == x || !std::isfinite(x_new)) break;
    const double y_new = a0 + x_new * (a1 + x_new * (a2 + 4.0 * x_new * x_new));
    if (std::abs(y_new) >= std::abs(y)) break;
    x = x_new;
    y = y_new;
  }
  const double det = x * x - x * mz + cov_xy;
  if (!std::isfinite(det) || std::abs(det) < 1e-300) return std::nullopt;
  const double cx = (m.xz * (m.yy - x) - m.yz * m.xy) / det / 2.0;
  const double cy = (m.yz * (m.xx - x) - m.xz * m.xy) / det / 2.0;
  const double r2 = cx * cx + cy * cy + mz - 2.0 * x;
  if (!std::isfinite(r2) || r2 <= 0.0) return std::nullopt;
  return Circle{Eigen::Vector2d(cx, cy) + m.mean, std::sqrt(r2)};
}

std::optional<Circle> kasa_circle_fit(std::span<const Eigen::Vector2d> points) {
  if (points.size() < 3) return std::nullopt;
  // x^2 + y^2 + D x + E y + F = 0, linear least squares.
  Eigen::MatrixXd a(points.size(), 3);
  Eigen::VectorXd b(points.size());
  const Moments m = centred_moments(points);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d p = points[i] - m.mean;
    a.row(static_cast<Eigen::Index>(i)) << p.x(), p.y(), 1.0;
    b(static_cast<Eigen::Index>(i)) = -(p.squaredNorm());
  }
  const Eigen::Vector3d s = a.colPivHouseholderQr().solve(b);
  const Eigen::Vector2d c(-s(0) / 2.0, -s(1) / 2.0);
  const double r2 = c.squaredNorm() - s(2);
  if (!std::isfinite(r2) || r2 <= 0.0) return std::nullopt;
  return Circle{c + m.mean, std::sqrt(r2)};
}

std::optional<GeometricCircleFit> geometric_circle_fit(std::span<const Eigen::Vector2d> points, const Circle& start) {
  if (points.size() < 4) return std::nullopt;
  Eigen::Vector3d theta(start.centre.x(), start.centre.y(), start.radius);
  auto cost_at = [&](const Eigen::Vector3d& t) {
    double sum = 0.0;
    for (const auto& p : points) {
      const double e = (p - t.head<2>()).norm() - t(2);
      sum += e * e;
    }
    return sum;
  };
  double cost = cost_at(theta);
  double lambda = 1e-6;
  bool converged = false;
  Eigen::Matrix3d jtj;
  for (int iter = 0; iter < 100; ++iter) {
    jtj.setZero();
    Eigen::Vector3d jte = Eigen::Vector3d::Zero();
    for (const auto& p : points) {
      const Eigen::Vector2d d = p - theta.head<2>();
      const double dist = d.norm();
      if (dist < 1e-12) continue;
      const Eigen::Vector3d j(-d.x() / dist, -d.y() / dist, -1.0);
      const double e = dist - theta(2);
      jtj += j * j.transpose();
      jte += j * e;
    }
    bool improved = false;
    for (int tries = 0; tries < 20 && !improved; ++tries) {
      Eigen::Matrix3d a = jtj;
      a.diagonal() *= 1.0 + lambda;
      const Eigen::Vector3d step = a.ldlt().solve(-jte);
      const Eigen::Vector3d next = theta + step;
      const double next_cost = cost_at(next);
      if (std::isfinite(next_cost) && next_cost <= cost) {
        const double change = cost - next_cost;
        theta = next;
        cost = next_cost;
        lambda = std::max(lambda / 10.0, 1e-12);
        improved = true;
        if (step.norm() < 1e-12 || change <= 1e-14 * (cost + 1e-30)) converged = true;
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved || converged) {
      converged = true;
      break;
    }
  }
  if (!std::isfinite(theta(2)) || theta(2) <= 0.0) return std::nullopt;
  GeometricCircleFit fit;
  fit.circle = Circle{theta.head<2>(), theta(2)};
  fit.converged = converged;
  const double n = static_cast<double>(points.size());
  fit.rms = std::sqrt(cost / n);
  const double variance = cost / (n - 3.0);
  // J^T J at the solution.
  jtj.setZero();
  for (const auto& p : points) {
    const Eigen::Vector2d d = p - theta.head<2>();
    const double dist = d.norm();
    if (dist < 1e-12) continue;
    const Eigen::Vector3d j(-d.x() / dist, -d.y() / dist, -1.0);
    jtj += j * j.transpose();
  }
  Eigen::FullPivLU<Eigen::Matrix3d> lu(jtj);
  if (!lu.isInvertible()) return std::nullopt;
  fit.covariance = variance * lu.inverse();
  return fit;
}

}  // namespace handeye::calib
