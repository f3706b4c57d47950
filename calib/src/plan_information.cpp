#include "handeye/calib/plan_information.h"
#include "handeye/calib/optics.h"
#include "handeye/common/angles.h"

#include "so3.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace handeye::calib {
namespace {

// The smallest eigenvalue of a determined information, relative to its largest.
constexpr double kDeterminedRatio = 1e-12;

// A weak prior (1 rad, 1 m) that lets the first picks of a greedy design be compared while fewer
// poses than unknowns are chosen; the predictions reported never include it.
PoseInformation weak_prior() {
  PoseInformation m = PoseInformation::Zero();
  m.diagonal().head<3>().setConstant(1.0);
  m.diagonal().tail<6>().setConstant(1e-6);
  return m;
}

Eigen::Matrix<double, 6, 6> standoff_scale(double standoff_mm) {
  Eigen::Matrix<double, 6, 6> s = Eigen::Matrix<double, 6, 6>::Identity();
  s.topLeftCorner<3, 3>() *= standoff_mm;
  return s;
}

double a_criterion(const PoseInformation& information, const Eigen::Matrix<double, 6, 6>& scale) {
  const Eigen::LDLT<PoseInformation> ldlt(information);
  if (ldlt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  const PoseInformation covariance = ldlt.solve(PoseInformation::Identity());
  return (scale * covariance.topLeftCorner<6, 6>() * scale).trace();
}

bool meets(const UncertaintyPrediction& p, const Tolerance& target) {
  if (!p.determined || !p.uncertainty.valid) return false;
  const auto& u = p.uncertainty;
  return *std::max_element(u.position_std_mm.begin(), u.position_std_mm.end()) <= target.position_mm &&
         *std::max_element(u.rotation_std_deg.begin(), u.rotation_std_deg.end()) <= target.rotation_deg;
}

}  // namespace

PoseInformation pose_information(const BundlePose& pose, const InformationModel& model) {
  const Eigen::Matrix3d rx = model.hand_eye.rotation();
  const Eigen::Vector3d tx = model.hand_eye.translation();
  const Eigen::Matrix3d rb = pose.flange.rotation();
  const Eigen::Vector3d view = (pose.flange * model.hand_eye).rotation().col(2);
  const double inv_sigma = 1.0 / std::max(model.range_noise_mm, 1e-6);
  // Columns: phi(3) t(3) c(3) | w(3) tau(3): the pose's correction last.
  Eigen::Matrix<double, 15, 15> h = Eigen::Matrix<double, 15, 15>::Zero();
  for (const auto& pt : pose.points_mm) {
    const Eigen::Vector3d q(pt.x(), 0.0, pt.y());
    const Eigen::Vector3d v = rx * q;
    const Eigen::Vector3d g = rb * (v + tx);
    const Eigen::Vector3d u = g + pose.flange.translation() - model.sphere_centre_base;
    const double len = u.norm();
    if (!(len > 0.0)) continue;
    const Eigen::Vector3d n = u / len;
    const Eigen::Vector3d a = rb.transpose() * n;
    const double weight = inv_sigma / std::max(n.dot(view), kMinIncidenceCos);
    Eigen::Matrix<double, 15, 1> j;
    j << v.cross(a), a, -n, g.cross(n), n;
    j *= weight;
    h.selfadjointView<Eigen::Lower>().rankUpdate(j);
  }
  h = h.selfadjointView<Eigen::Lower>();
  PoseInformation h_gg = h.topLeftCorner<9, 9>();
  const bool with_correction = model.robot.position_mm > 0.0 || model.robot.rotation_deg > 0.0;
  if (!with_correction) return h_gg;
  Eigen::Matrix<double, 6, 6> h_cc = h.bottomRightCorner<6, 6>();
  const double rot_sigma = std::max(radians(model.robot.rotation_deg), 1e-9);
  const double pos_sigma = std::max(model.robot.position_mm, 1e-9);
  h_cc.diagonal().head<3>().array() += 1.0 / (rot_sigma * rot_sigma);
  h_cc.diagonal().tail<3>().array() += 1.0 / (pos_sigma * pos_sigma);
  const Eigen::Matrix<double, 6, 9> h_cg = h.bottomLeftCorner<6, 9>();
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(h_cc);
  return h_gg - h_cg.transpose() * ldlt.solve(h_cg);
}

UncertaintyPrediction predict_uncertainty(const PoseInformation& total) {
  UncertaintyPrediction out;
  const Eigen::SelfAdjointEigenSolver<PoseInformation> eig(total);
  if (eig.info() != Eigen::Success) return out;
  const double largest = eig.eigenvalues().maxCoeff();
  const double smallest = eig.eigenvalues().minCoeff();
  out.determined = largest > 0.0 && smallest > kDeterminedRatio * largest;
  if (!out.determined) return out;
  const PoseInformation covariance =
      eig.eigenvectors() * eig.eigenvalues().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  out.uncertainty = describe_uncertainty(covariance.topLeftCorner<6, 6>());
  return out;
}

UncertaintyPrediction predict_uncertainty(const std::vector<PoseInformation>& poses) {
  PoseInformation total = PoseInformation::Zero();
  for (const auto& p : poses) total += p;
  return predict_uncertainty(total);
}

PoseSelection select_poses(const PoseSelectionProblem& problem) {
  PoseSelection out;
  const std::size_t n = problem.candidates.size();
  std::vector<bool> taken(n, false);
  PoseInformation total = PoseInformation::Zero();
  const auto scale = standoff_scale(problem.standoff_mm);
  const PoseInformation prior = weak_prior();
  auto take = [&](std::size_t k) {
    taken[k] = true;
    total += problem.candidates[k];
    out.chosen.push_back(k);
    out.after_each.push_back(predict_uncertainty(total));
    if (problem.target && out.chosen.size() >= problem.min_poses && meets(out.after_each.back(), *problem.target)) {
      out.target_reached = true;
    }
  };
  for (std::size_t k : problem.first) {
    if (k >= n)
      throw std::invalid_argument("pose selection: first pose " + std::to_string(k) + " of " + std::to_string(n) +
                                  " candidates");
    if (taken[k] || out.chosen.size() >= problem.max_poses) continue;
    take(k);
  }
  while (!out.target_reached && out.chosen.size() < problem.max_poses) {
    std::size_t best = n;
    double best_value = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < n; ++k) {
      if (taken[k]) continue;
      const double value = a_criterion(total + prior + problem.candidates[k], scale);
      if (value < best_value) {
        best_value = value;
        best = k;
      }
    }
    if (best == n) break;  // every candidate taken
    take(best);
  }
  return out;
}

double move_seconds(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to, double speed_mm_s,
                    double orientation_speed_deg_s) {
  const double distance = (to.translation() - from.translation()).norm();
  const double angle = degrees(so3::log(from.rotation().transpose() * to.rotation()).norm());
  return std::max(distance / speed_mm_s, angle / orientation_speed_deg_s);
}

std::vector<std::size_t> order_for_travel(const std::vector<Eigen::Isometry3d>& flanges, std::size_t start,
                                          double speed_mm_s, double orientation_speed_deg_s) {
  std::vector<std::size_t> order;
  if (flanges.empty()) return order;
  if (start >= flanges.size())
    throw std::invalid_argument("travel order: start " + std::to_string(start) + " of " +
                                std::to_string(flanges.size()) + " poses");
  std::vector<bool> visited(flanges.size(), false);
  std::size_t at = start;
  visited[at] = true;
  order.push_back(at);
  while (order.size() < flanges.size()) {
    std::size_t next = flanges.size();
    double nearest = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < flanges.size(); ++k) {
      if (visited[k]) continue;
      const double d = move_seconds(flanges[at], flanges[k], speed_mm_s, orientation_speed_deg_s);
      if (d < nearest) {
        nearest = d;
        next = k;
      }
    }
    visited[next] = true;
    order.push_back(next);
    at = next;
  }
  // 2-opt on the open path (its start fixed): reverse a stretch whenever that shortens it.
  auto cost = [&](std::size_t a, std::size_t b) {
    return move_seconds(flanges[order[a]], flanges[order[b]], speed_mm_s, orientation_speed_deg_s);
  };
  const std::size_t n = order.size();
  for (bool improved = true; improved;) {
    improved = false;
    for (std::size_t i = 1; i + 1 < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) {
        const double before = cost(i - 1, i) + (j + 1 < n ? cost(j, j + 1) : 0.0);
        const double after = cost(i - 1, j) + (j + 1 < n ? cost(i, j + 1) : 0.0);
        if (after < before - 1e-9) {
          std::reverse(order.begin() + static_cast<std::ptrdiff_t>(i),
                       order.begin() + static_cast<std::ptrdiff_t>(j) + 1);
          improved = true;
        }
      }
    }
  }
  return order;
}

}  // namespace handeye::calib
