#include "handeye/calib/sphere_arc.h"
#include "handeye/common/angles.h"

#include "handeye/calib/number_text.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <random>

namespace handeye::calib {
namespace {

std::optional<Circle> circle_through(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const Eigen::Vector2d ab = b - a;
  const Eigen::Vector2d ac = c - a;
  const double det = 2.0 * (ab.x() * ac.y() - ab.y() * ac.x());
  if (std::abs(det) < 1e-12) return std::nullopt;
  const double ab2 = ab.squaredNorm();
  const double ac2 = ac.squaredNorm();
  const Eigen::Vector2d centre(a.x() + (ac.y() * ab2 - ab.y() * ac2) / det,
                               a.y() + (ab.x() * ac2 - ac.x() * ab2) / det);
  return Circle{centre, (a - centre).norm()};
}

// Visible sphere points face the sensor: above the circle centre in z.
bool on_visible_side(const Eigen::Vector2d& p, const Circle& c) {
  return p.y() > c.centre.y();
}

std::vector<std::size_t> points_near(const std::vector<Eigen::Vector2d>& pts, const Circle& c, double band,
                                     double min_height) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto& p = pts[i];
    if (std::abs((p - c.centre).norm() - c.radius) < band && p.y() - c.centre.y() > min_height) out.push_back(i);
  }
  return out;
}

std::vector<Eigen::Vector2d> select(const std::vector<Eigen::Vector2d>& pts, const std::vector<std::size_t>& idx) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(idx.size());
  for (auto i : idx) out.push_back(pts[i]);
  return out;
}

double robust_rms(const std::vector<Eigen::Vector2d>& pts, const Circle& c) {
  std::vector<double> r;
  r.reserve(pts.size());
  for (const auto& p : pts) r.push_back(std::abs((p - c.centre).norm() - c.radius));
  if (r.empty()) return 0.0;
  auto mid = r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2);
  std::nth_element(r.begin(), mid, r.end());
  return 1.4826 * *mid;
}

// a of optics.h for the points near `circle`: one Gauss-Newton step of the circle's residuals
// with a as a fourth unknown (the circle absorbs a constant and a tilt; the grazing growth is a's).
struct BiasStep {
  double delta_mm = 0.0;
  double std_mm = 0.0;
  std::size_t grazing = 0;
};

BiasStep bias_step(const std::vector<Eigen::Vector2d>& corrected, const std::vector<Eigen::Vector2d>& raw,
                   const Circle& circle, double big_r, const OpticsOptions& optics) {
  BiasStep step;
  Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
  Eigen::Vector4d jte = Eigen::Vector4d::Zero();
  double ee = 0.0;
  for (std::size_t i = 0; i < corrected.size(); ++i) {
    const Eigen::Vector2d v = corrected[i] - circle.centre;
    const double dist = v.norm();
    if (dist <= 0.0) continue;
    const Eigen::Vector2d u = v / dist;
    const double c = incidence_cos(raw[i], circle, big_r);
    const double g = range_bias_mm(c, 1.0, optics);
    if (g > 0.0) ++step.grazing;
    // The residual of a corrected point falls by u_z per unit of extra range correction.
    const Eigen::Vector4d j(-u.x(), -u.y(), -1.0, -g * u.y());
    const double e = dist - circle.radius;
    jtj += j * j.transpose();
    jte += j * e;
    ee += e * e;
  }
  if (corrected.size() < 8) return step;
  const Eigen::Vector4d x = jtj.ldlt().solve(jte);
  const double dof = static_cast<double>(corrected.size()) - 4.0;
  const double var = std::max(ee - x.dot(jte), 0.0) / dof;
  const Eigen::Matrix4d inv = jtj.inverse();
  step.delta_mm = -x(3);
  step.std_mm = std::sqrt(std::max(inv(3, 3) * var, 0.0));
  return step;
}

ArcFitResult refuse(ArcFitResult r, ArcFitStatus status, std::string reason) {
  r.status = status;
  r.reason = std::move(reason);
  return r;
}

}  // namespace

const char* to_string(ArcFitStatus status) {
  switch (status) {
    case ArcFitStatus::ok:
      return "ok";
    case ArcFitStatus::too_few_points:
      return "too few points";
    case ArcFitStatus::no_arc_found:
      return "no arc found";
    case ArcFitStatus::too_few_inliers:
      return "too few inliers";
    case ArcFitStatus::arc_too_short:
      return "arc too short";
    case ArcFitStatus::radius_too_large:
      return "circle radius larger than the sphere";
    case ArcFitStatus::offset_ill_conditioned:
      return "centre offset badly conditioned";
  }
  return "unknown";
}

ArcFitResult fit_sphere_arc(const ArcFitProblem& problem) {
  const auto& pts = problem.points_mm;
  const auto& opt = problem.options;
  const double big_r = problem.sphere_radius_mm;
  ArcFitResult result;
  if (pts.size() < std::max<std::size_t>(opt.min_inliers, 3)) {
    return refuse(result, ArcFitStatus::too_few_points,
                  std::to_string(pts.size()) + " points, need at least " + std::to_string(opt.min_inliers));
  }

  // RANSAC: the arc spans at most 2R in x, so the 2nd and 3rd samples come from that window.
  std::vector<std::size_t> order(pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return pts[a].x() < pts[b].x(); });
  std::mt19937 rng(opt.seed);
  std::optional<Circle> best;
  std::size_t best_count = 0;
  const double max_r = big_r + opt.max_radius_excess_mm;
  const double search_max_r = 1.5 * big_r;  // larger circles are found, then refused by name
  for (int it = 0; it < opt.ransac_iterations; ++it) {
    const std::size_t ia = std::uniform_int_distribution<std::size_t>(0, order.size() - 1)(rng);
    const double xa = pts[order[ia]].x();
    const auto lo = std::lower_bound(order.begin(), order.end(), xa - 2.0 * big_r,
                                     [&](std::size_t i, double x) { return pts[i].x() < x; });
    const auto hi = std::upper_bound(order.begin(), order.end(), xa + 2.0 * big_r,
                                     [&](double x, std::size_t i) { return x < pts[i].x(); });
    const auto window = static_cast<std::size_t>(hi - lo);
    if (window < 3) continue;
    std::uniform_int_distribution<std::size_t> pick(0, window - 1);
    const std::size_t ib = *(lo + static_cast<std::ptrdiff_t>(pick(rng)));
    const std::size_t ic = *(lo + static_cast<std::ptrdiff_t>(pick(rng)));
    const std::size_t a = order[ia];
    if (a == ib || a == ic || ib == ic) continue;
    const auto c = circle_through(pts[a], pts[ib], pts[ic]);
    if (!c || c->radius > search_max_r || c->radius < 0.1 * big_r) continue;
    if (!on_visible_side(pts[a], *c) || !on_visible_side(pts[ib], *c) || !on_visible_side(pts[ic], *c)) continue;
    std::size_t count = 0;
    for (const auto& p : pts) {
      if (std::abs((p - c->centre).norm() - c->radius) < opt.ransac_threshold_mm && p.y() > c->centre.y()) ++count;
    }
    if (count > best_count) {
      best_count = count;
      best = c;
    }
  }
  if (!best || best_count < 3) return refuse(result, ArcFitStatus::no_arc_found, "no circle of radius <= R fits");

  // Refine: Hyper seed, geometric fit, re-select with a band from the robust rms; then drop the
  // grazing-angle points (sphere normal far from the view direction: (z - zc) / R small).
  const double trim_deg = opt.optics.correct ? opt.optics.max_incidence_deg : opt.max_incidence_deg;
  const double min_height = big_r * std::cos(trim_deg / kDegPerRad);
  Circle circle = *best;
  std::vector<std::size_t> inliers = points_near(pts, circle, opt.ransac_threshold_mm, 0.0);
  std::optional<GeometricCircleFit> fit;
  for (int round = 0; round < 4; ++round) {
    const bool last = round == 3;
    auto selected = select(pts, inliers);
    if (selected.size() < 4) break;
    const auto seed = hyper_circle_fit(selected);
    fit = geometric_circle_fit(selected, seed ? *seed : circle);
    if (!fit) break;
    circle = fit->circle;
    const double band = std::max(3.5 * robust_rms(selected, circle), opt.min_inlier_band_mm);
    inliers = points_near(pts, circle, band, last ? min_height : 0.0);
    if (last) {
      selected = select(pts, inliers);
      if (selected.size() >= 4) fit = geometric_circle_fit(selected, circle);
    }
  }
  // The optics correction: estimate a with the circle, correct, refit, re-select; a profile
  // without enough grazing points to show a takes the sensor-class default.
  result.optics = opt.optics;
  if (fit && opt.optics.correct) {
    double bias = opt.optics.default_bias_mm;
    bool estimated = false;
    double bias_std = 0.0;
    for (int round = 0; round < 4 && fit; ++round) {
      result.grazing_bias_mm = bias;
      result.inliers = inliers;
      const auto raw = select(pts, inliers);
      auto corrected = corrected_inliers(pts, result, big_r);
      if (corrected.size() < 4) break;
      fit = geometric_circle_fit(corrected, circle);
      if (!fit) break;
      circle = fit->circle;
      result.circle = circle;
      corrected = corrected_inliers(pts, result, big_r);
      const BiasStep step = bias_step(corrected, raw, circle, big_r, opt.optics);
      if (step.grazing >= opt.optics.min_grazing_points && step.std_mm <= opt.optics.max_bias_std_mm) {
        bias += step.delta_mm;
        estimated = true;
        bias_std = step.std_mm;
      }
      // Re-select among all points, corrected with this circle and bias.
      std::vector<std::size_t> next;
      const double band = std::max(3.5 * robust_rms(corrected, circle), opt.min_inlier_band_mm);
      for (std::size_t i = 0; i < pts.size(); ++i) {
        if (pts[i].y() - circle.centre.y() <= min_height) continue;
        const Eigen::Vector2d q = corrected_point(pts[i], circle, big_r, bias, opt.optics);
        if (std::abs((q - circle.centre).norm() - circle.radius) < band) next.push_back(i);
      }
      inliers = next;
    }
    result.grazing_bias_mm = bias;
    result.grazing_bias_std_mm = bias_std;
    result.grazing_bias_estimated = estimated;
    result.inliers = inliers;
    const auto corrected = corrected_inliers(pts, result, big_r);
    if (corrected.size() >= 4) fit = geometric_circle_fit(corrected, circle);
  }
  if (!fit || inliers.size() < opt.min_inliers) {
    result.inliers = inliers;
    return refuse(
        result, ArcFitStatus::too_few_inliers,
        std::to_string(inliers.size()) + " points on the arc, need at least " + std::to_string(opt.min_inliers));
  }
  result.circle = fit->circle;
  result.covariance = fit->covariance;
  result.rms_mm = fit->rms;
  result.inliers = inliers;
  double lo_angle = 1e9, hi_angle = -1e9;
  for (auto i : inliers) {
    const Eigen::Vector2d d = pts[i] - result.circle.centre;
    const double a = std::atan2(d.x(), d.y()) * kDegPerRad;  // 0 at the top of the circle
    lo_angle = std::min(lo_angle, a);
    hi_angle = std::max(hi_angle, a);
  }
  result.arc_angle_deg = hi_angle - lo_angle;
  const double r = result.circle.radius;
  const double sigma_r = std::sqrt(std::max(result.covariance(2, 2), 0.0));
  if (r * r < big_r * big_r) {
    result.offset_mm = std::sqrt(big_r * big_r - r * r);
    result.offset_std_mm = r * sigma_r / result.offset_mm;
  } else {
    result.offset_mm = 0.0;
    result.offset_std_mm = std::numeric_limits<double>::infinity();
  }

  if (result.arc_angle_deg < opt.min_arc_deg) {
    return refuse(
        result, ArcFitStatus::arc_too_short,
        "arc of " + fixed_text(result.arc_angle_deg, 1) + " deg, need at least " + fixed_text(opt.min_arc_deg, 1));
  }
  if (r > max_r) {
    return refuse(result, ArcFitStatus::radius_too_large,
                  "circle radius " + fixed_text(r) + " mm exceeds the sphere radius " + fixed_text(big_r) + " mm");
  }
  const double fraction = result.offset_mm / big_r;
  if (fraction < opt.min_offset_fraction || fraction > opt.max_offset_fraction) {
    return refuse(result, ArcFitStatus::offset_ill_conditioned,
                  "centre offset d = " + fixed_text(result.offset_mm) + " mm (d/R = " + fixed_text(fraction, 2) +
                      ", +-" + fixed_text(result.offset_std_mm) + " mm) outside [" +
                      fixed_text(opt.min_offset_fraction, 2) + ", " + fixed_text(opt.max_offset_fraction, 2) + "] R");
  }
  result.status = ArcFitStatus::ok;
  return result;
}

std::vector<Eigen::Vector2d> corrected_inliers(const std::vector<Eigen::Vector2d>& points_mm,
                                               const ArcFitResult& result, double sphere_radius_mm) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(result.inliers.size());
  for (auto k : result.inliers) {
    if (k < points_mm.size())
      out.push_back(
          corrected_point(points_mm[k], result.circle, sphere_radius_mm, result.grazing_bias_mm, result.optics));
  }
  return out;
}

}  // namespace handeye::calib
