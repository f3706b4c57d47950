#include "handeye/calib/centres_solver.h"

#include "robust_stats.h"
#include "so3.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace handeye::calib {
namespace {

using Matrix15 = Eigen::Matrix<double, 15, 15>;
using Vector15 = Eigen::Matrix<double, 15, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Vector6 = Eigen::Matrix<double, 6, 1>;

Eigen::Vector3d centre_of(const CentreObservation& o, int sign) {
  return {o.circle_centre.x(), sign * o.offset_mm, o.circle_centre.y()};
}

// Normal equations of R_i (R_X p_i + t_X) - c = -t_i, linear in (vec R_X, t_X, c), for one pose.
struct PoseRows {
  Matrix15 normal;
  Vector15 rhs;
};

PoseRows rows_for(const Eigen::Isometry3d& b, const Eigen::Vector3d& p) {
  Eigen::Matrix<double, 3, 15> a;
  const Eigen::Matrix3d r = b.rotation();
  a.block<3, 3>(0, 0) = p.x() * r;
  a.block<3, 3>(0, 3) = p.y() * r;
  a.block<3, 3>(0, 6) = p.z() * r;
  a.block<3, 3>(0, 9) = r;
  a.block<3, 3>(0, 12) = -Eigen::Matrix3d::Identity();
  return {a.transpose() * a, a.transpose() * (-b.translation())};
}

// t_X and c that minimise the centre residuals of `members` for a given R_X (linear).
void solve_translation(const std::vector<CentreObservation>& obs, const std::vector<int>& signs,
                       const std::vector<std::size_t>& members, const Eigen::Matrix3d& rx, Eigen::Vector3d& t,
                       Eigen::Vector3d& c) {
  Vector6 g = Vector6::Zero();
  Matrix6 h = Matrix6::Zero();
  for (auto i : members) {
    const Eigen::Matrix3d r = obs[i].flange.rotation();
    const Eigen::Vector3d k = -obs[i].flange.translation() - r * rx * centre_of(obs[i], signs[i]);
    g.head<3>() += r.transpose() * k;
    g.tail<3>() -= k;
    h.block<3, 3>(0, 0) += Eigen::Matrix3d::Identity();
    h.block<3, 3>(0, 3) -= r.transpose();
    h.block<3, 3>(3, 0) -= r;
    h.block<3, 3>(3, 3) += Eigen::Matrix3d::Identity();
  }
  const Vector6 tc = h.ldlt().solve(g);
  t = tc.head<3>();
  c = tc.tail<3>();
}

double centre_cost(const std::vector<CentreObservation>& obs, const std::vector<int>& signs,
                   const std::vector<std::size_t>& members, const Eigen::Matrix3d& rx, const Eigen::Vector3d& t,
                   const Eigen::Vector3d& c) {
  double cost = 0.0;
  for (auto i : members) cost += (obs[i].flange * (rx * centre_of(obs[i], signs[i]) + t) - c).squaredNorm();
  return std::isfinite(cost) ? cost : std::numeric_limits<double>::infinity();
}

// Everything about the pose set that does not depend on the signs.
class SignEvaluator {
 public:
  SignEvaluator(const std::vector<CentreObservation>& obs) : obs_(obs) {
    plus_.reserve(obs.size());
    minus_.reserve(obs.size());
    for (const auto& o : obs) {
      plus_.push_back(rows_for(o.flange, centre_of(o, +1)));
      minus_.push_back(rows_for(o.flange, centre_of(o, -1)));
    }
  }

  const PoseRows& rows(std::size_t i, int sign) const { return sign > 0 ? plus_[i] : minus_[i]; }

  // The linear seed of an assignment given the summed normal equations of all poses in `members`.
  LinearHandEye evaluate(const Matrix15& normal, const Vector15& rhs, const std::vector<int>& signs,
                         const std::vector<std::size_t>& members) const {
    LinearHandEye out;
    const Vector15 x = normal.ldlt().solve(rhs);
    Eigen::Matrix3d m;
    m.col(0) = x.segment<3>(0);
    m.col(1) = x.segment<3>(3);
    m.col(2) = x.segment<3>(6);
    const Eigen::Matrix3d rx = so3::project(m);
    Eigen::Vector3d t, c;
    solve_translation(obs_, signs, members, rx, t, c);
    out.hand_eye.linear() = rx;
    out.hand_eye.translation() = t;
    out.sphere_centre_base = c;
    out.cost_mm2 = centre_cost(obs_, signs, members, rx, t, c);
    return out;
  }

  LinearHandEye evaluate_all(const std::vector<int>& signs) const {
    Matrix15 normal = Matrix15::Zero();
    Vector15 rhs = Vector15::Zero();
    std::vector<std::size_t> members(obs_.size());
    std::iota(members.begin(), members.end(), std::size_t{0});
    for (auto i : members) {
      normal += rows(i, signs[i]).normal;
      rhs += rows(i, signs[i]).rhs;
    }
    return evaluate(normal, rhs, signs, members);
  }

 private:
  const std::vector<CentreObservation>& obs_;
  std::vector<PoseRows> plus_, minus_;
};

// The rigid fit: sum |B_i (R_X p_i + t_X) - c|^2 over R_X on SO(3) (X <- exp(phi) X), t_X, c by
// Gauss-Newton with Levenberg-Marquardt damping from a start rotation (t_X, c solved for it).
struct RigidFit {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  double cost = std::numeric_limits<double>::infinity();
};

// Iterations from `cur` (at most max_iterations).
RigidFit refine_rigid(const std::vector<CentreObservation>& obs, const std::vector<int>& signs,
                      const std::vector<std::size_t>& members, RigidFit cur, int max_iterations) {
  using Matrix9 = Eigen::Matrix<double, 9, 9>;
  using Vector9 = Eigen::Matrix<double, 9, 1>;
  if (!std::isfinite(cur.cost)) return cur;
  double lambda = 1e-3;
  for (int it = 0; it < max_iterations; ++it) {
    Matrix9 h = Matrix9::Zero();
    Vector9 g = Vector9::Zero();
    for (auto i : members) {
      const Eigen::Matrix3d rb = obs[i].flange.rotation();
      const Eigen::Vector3d q = cur.r * centre_of(obs[i], signs[i]);
      const Eigen::Vector3d e = rb * (q + cur.t) + obs[i].flange.translation() - cur.c;
      Eigen::Matrix<double, 3, 9> j;
      j.block<3, 3>(0, 0) = -rb * so3::skew(q);
      j.block<3, 3>(0, 3) = rb;
      j.block<3, 3>(0, 6) = -Eigen::Matrix3d::Identity();
      h.noalias() += j.transpose().lazyProduct(j);
      g.noalias() += j.transpose().lazyProduct(e);
    }
    bool accepted = false;
    while (lambda < 1e6) {
      Matrix9 damped = h;
      damped.diagonal() += lambda * h.diagonal() + Vector9::Constant(1e-12);
      const Vector9 dx = -damped.llt().solve(g);
      RigidFit next;
      next.r = so3::exp(dx.head<3>()) * cur.r;
      next.t = cur.t + dx.segment<3>(3);
      next.c = cur.c + dx.tail<3>();
      next.cost = centre_cost(obs, signs, members, next.r, next.t, next.c);
      if (next.cost < cur.cost) {
        accepted = cur.cost - next.cost > 1e-10 * cur.cost && dx.norm() > 1e-9;
        cur = next;
        lambda = std::max(lambda * 0.1, 1e-9);
        break;
      }
      lambda *= 10.0;
    }
    if (!accepted) break;
  }
  return cur;
}

RigidFit start_at(const std::vector<CentreObservation>& obs, const std::vector<int>& signs,
                  const std::vector<std::size_t>& members, const Eigen::Matrix3d& start) {
  RigidFit cur;
  cur.r = start;
  solve_translation(obs, signs, members, cur.r, cur.t, cur.c);
  cur.cost = centre_cost(obs, signs, members, cur.r, cur.t, cur.c);
  return cur;
}

constexpr int kRigidIterations = 30;

RigidFit rigid_fit(const std::vector<CentreObservation>& obs, const std::vector<int>& signs,
                   const std::vector<std::size_t>& members, const Eigen::Matrix3d& start) {
  return refine_rigid(obs, signs, members, start_at(obs, signs, members, start), kRigidIterations);
}

// From many starts: a few iterations each, then the three lowest to convergence.
RigidFit rigid_fit_multistart(const std::vector<CentreObservation>& obs, const std::vector<int>& signs,
                              const std::vector<std::size_t>& members, const std::vector<Eigen::Matrix3d>& starts) {
  std::vector<RigidFit> fits;
  fits.reserve(starts.size());
  for (const auto& start : starts)
    fits.push_back(refine_rigid(obs, signs, members, start_at(obs, signs, members, start), 4));
  const std::size_t keep = std::min<std::size_t>(3, fits.size());
  std::partial_sort(fits.begin(), fits.begin() + static_cast<std::ptrdiff_t>(keep), fits.end(),
                    [](const RigidFit& a, const RigidFit& b) { return a.cost < b.cost; });
  RigidFit best;
  for (std::size_t k = 0; k < keep; ++k) {
    RigidFit f = refine_rigid(obs, signs, members, fits[k], kRigidIterations);
    if (f.cost < best.cost) best = f;
  }
  return best;
}

// The 24 rotations of a cube: starts that reach the global minimum of a small rigid fit.
const std::vector<Eigen::Matrix3d>& cube_rotations() {
  static const std::vector<Eigen::Matrix3d> rotations = [] {
    std::vector<Eigen::Matrix3d> out;
    const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (const auto& p : perms) {
      for (int signs = 0; signs < 8; ++signs) {
        Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
        for (int row = 0; row < 3; ++row) m(row, p[row]) = (signs >> row) & 1 ? -1.0 : 1.0;
        if (m.determinant() > 0) out.push_back(m);
      }
    }
    return out;
  }();
  return rotations;
}

double rotation_distance(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return so3::log(a.rotation().transpose() * b.rotation()).norm();
}

// Up to `limit` of the unknown-sign poses, spread in orientation (farthest-point order).
std::vector<std::size_t> spread_subset(const std::vector<CentreObservation>& obs,
                                       const std::vector<std::size_t>& unknown, std::size_t limit) {
  std::vector<std::size_t> chosen{unknown.front()};
  std::vector<double> nearest(unknown.size(), std::numeric_limits<double>::infinity());
  while (chosen.size() < limit) {
    std::size_t best = 0;
    double best_distance = -1.0;
    for (std::size_t k = 0; k < unknown.size(); ++k) {
      nearest[k] = std::min(nearest[k], rotation_distance(obs[unknown[k]].flange, obs[chosen.back()].flange));
      if (nearest[k] > best_distance) {
        best_distance = nearest[k];
        best = k;
      }
    }
    if (best_distance <= 0.0) break;
    chosen.push_back(unknown[best]);
  }
  return chosen;
}

// Which sign puts B_i X p_i nearer the sphere centre of a fit.
int better_sign(const CentreObservation& o, const RigidFit& fit) {
  const double plus = (o.flange * (fit.r * centre_of(o, +1) + fit.t) - fit.c).squaredNorm();
  const double minus = (o.flange * (fit.r * centre_of(o, -1) + fit.t) - fit.c).squaredNorm();
  return plus <= minus ? 1 : -1;
}

// Branch and bound over the signs: `order` first (known signs, then unknown ones spread in
// orientation), then at each node the pose whose sign matters most. A node is an assignment of the first k poses; its
// rigid cost is a lower bound of the cost of every completion (dropping poses cannot raise the minimum of a sum of
// squares), so a node whose cost is not below the keep-th best complete cost found so far holds none of the keep lowest
// assignments and is pruned. Nodes are fitted from the parent's solution and the linear seed; the first fitted depth
// from the linear seed and the 24 cube rotations.
class SignBranchAndBound {
 public:
  SignBranchAndBound(const CentresProblem& problem, std::vector<std::size_t> order, std::vector<int> signs)
      : obs_(problem.observations),
        ev_(obs_),
        order_(std::move(order)),
        signs_(std::move(signs)),
        keep_(std::max<std::size_t>(problem.keep_candidates, 1)),
        budget_(problem.node_budget),
        assigned_(obs_.size(), false) {}

  SignSearchResult run() {
    // Every assignment of the first poses (order_), fitted from many starts, best first.
    struct Start {
      std::vector<int> signs;
      RigidFit fit;
      Matrix15 normal;
      Vector15 rhs;
    };
    std::vector<Start> starts;
    std::vector<std::size_t> free;
    for (auto i : order_) {
      if (obs_[i].y_sign == 0) free.push_back(i);
    }
    members_ = order_;
    for (std::uint64_t bits = 0; bits < (std::uint64_t{1} << free.size()); ++bits) {
      for (std::size_t k = 0; k < free.size(); ++k) signs_[free[k]] = (bits >> k) & 1 ? -1 : 1;
      Start start{signs_, {}, Matrix15::Zero(), Vector15::Zero()};
      for (auto i : order_) {
        start.normal += ev_.rows(i, signs_[i]).normal;
        start.rhs += ev_.rows(i, signs_[i]).rhs;
      }
      start.fit = fit_node(start.normal, start.rhs, nullptr);
      starts.push_back(std::move(start));
    }
    std::stable_sort(starts.begin(), starts.end(),
                     [](const Start& a, const Start& b) { return a.fit.cost < b.fit.cost; });
    for (auto i : order_) assigned_[i] = true;
    for (const auto& start : starts) {
      if (!(start.fit.cost < bound()) || (aborted_ && !best_.empty())) continue;
      signs_ = start.signs;
      descend(start.normal, start.rhs, start.fit);
    }
    SignSearchResult out;
    out.candidates = std::move(best_);
    out.exhaustive = !aborted_;
    out.assignments_evaluated = fits_;
    return out;
  }

 private:
  double bound() const {
    return best_.size() < keep_ ? std::numeric_limits<double>::infinity() : best_.back().cost_mm2;
  }

  void offer(const RigidFit& fit) {
    if (!std::isfinite(fit.cost) || fit.cost >= bound()) return;
    SignCandidate c;
    c.signs = signs_;
    c.cost_mm2 = fit.cost;
    c.hand_eye.linear() = fit.r;
    c.hand_eye.translation() = fit.t;
    c.sphere_centre_base = fit.c;
    auto at = std::upper_bound(best_.begin(), best_.end(), fit.cost,
                               [](double v, const SignCandidate& k) { return v < k.cost_mm2; });
    best_.insert(at, std::move(c));
    if (best_.size() > keep_) best_.pop_back();
  }

  // From the parent's solution; a node that would be pruned is fitted again from the linear
  // seed, so that a local minimum does not prune it. Without a parent (the first fitted depth):
  // the lowest of the linear seed and the 24 cube rotations.
  RigidFit fit_node(const Matrix15& normal, const Vector15& rhs, const RigidFit* parent) {
    ++fits_;
    if (parent != nullptr) {
      RigidFit f = rigid_fit(obs_, signs_, members_, parent->r);
      if (f.cost < bound()) return f;
    }
    std::vector<Eigen::Matrix3d> starts{ev_.evaluate(normal, rhs, signs_, members_).hand_eye.rotation()};
    if (parent == nullptr) starts.insert(starts.end(), cube_rotations().begin(), cube_rotations().end());
    return rigid_fit_multistart(obs_, signs_, members_, starts);
  }

  // The poses in members_ are assigned; `fit` is their rigid fit.
  void descend(const Matrix15& normal, const Vector15& rhs, const RigidFit& fit) {
    if (members_.size() == obs_.size()) {
      offer(fit);
      return;
    }
    const std::size_t i = most_decisive(fit);
    const bool known = obs_[i].y_sign != 0;
    const int first = known ? (obs_[i].y_sign > 0 ? 1 : -1) : better_sign(obs_[i], fit);
    struct Child {
      int sign;
      Matrix15 normal;
      Vector15 rhs;
      RigidFit fit;
    };
    std::vector<Child> children;
    for (int sign : {first, -first}) {
      if (known && sign != first) continue;
      Child child{sign, normal + ev_.rows(i, sign).normal, rhs + ev_.rows(i, sign).rhs, {}};
      signs_[i] = sign;
      members_.push_back(i);
      child.fit = fit_node(child.normal, child.rhs, &fit);
      members_.pop_back();
      if (child.fit.cost < bound()) children.push_back(std::move(child));  // else pruned (NaN too)
    }
    if (children.size() == 2 && children[1].fit.cost < children[0].fit.cost) std::swap(children[0], children[1]);
    for (std::size_t k = 0; k < children.size(); ++k) {
      auto& child = children[k];
      if (k > 0 && (aborted_ || !(child.fit.cost < bound()))) continue;
      if (fits_ >= budget_) aborted_ = true;  // from here on only the best child: one more leaf
      signs_[i] = child.sign;
      members_.push_back(i);
      assigned_[i] = true;
      descend(child.normal, child.rhs, child.fit);
      assigned_[i] = false;
      members_.pop_back();
    }
    signs_[i] = known ? first : 0;
  }

  // The unassigned pose whose two signs differ most under the node's fit: its wrong sign is the
  // most expensive, so that branch is pruned soonest.
  std::size_t most_decisive(const RigidFit& fit) const {
    std::size_t best = 0;
    double best_gap = -1.0;
    for (std::size_t i = 0; i < obs_.size(); ++i) {
      if (assigned_[i]) continue;
      const CentreObservation& o = obs_[i];
      const double plus = (o.flange * (fit.r * centre_of(o, +1) + fit.t) - fit.c).norm();
      const double minus = (o.flange * (fit.r * centre_of(o, -1) + fit.t) - fit.c).norm();
      if (std::abs(plus - minus) > best_gap) {
        best_gap = std::abs(plus - minus);
        best = i;
      }
    }
    return best;
  }

  const std::vector<CentreObservation>& obs_;
  SignEvaluator ev_;
  std::vector<std::size_t> order_;
  std::vector<int> signs_;
  std::size_t keep_;
  std::size_t budget_;
  std::vector<bool> assigned_;
  std::vector<std::size_t> members_;
  std::vector<SignCandidate> best_;
  std::size_t fits_ = 0;
  bool aborted_ = false;
};

struct CentreCost {
  Eigen::Matrix3d rb;
  Eigen::Vector3d tb;
  CentreObservation o;
  int sign;

  template <class T>
  bool operator()(const T* q, const T* t, const T* c, const T* radius, T* residual) const {
    T p[3];
    p[0] = T(o.circle_centre.x());
    p[2] = T(o.circle_centre.y());
    if (o.circle_radius_mm > 0.0) {
      T d2 = radius[0] * radius[0] - T(o.circle_radius_mm * o.circle_radius_mm);
      if (d2 < T(1e-12)) d2 = T(1e-12);
      p[1] = T(static_cast<double>(sign)) * sqrt(d2);
    } else {
      p[1] = T(sign * o.offset_mm);
    }
    T f[3];
    ceres::QuaternionRotatePoint(q, p, f);
    for (int k = 0; k < 3; ++k) f[k] += t[k];
    for (int row = 0; row < 3; ++row) {
      residual[row] = T(rb(row, 0)) * f[0] + T(rb(row, 1)) * f[1] + T(rb(row, 2)) * f[2] + T(tb(row)) - c[row];
    }
    return true;
  }
};

}  // namespace

LinearHandEye linear_hand_eye(const std::vector<Eigen::Isometry3d>& flanges,
                              const std::vector<Eigen::Vector3d>& centres_sensor) {
  std::vector<CentreObservation> obs;
  std::vector<int> signs;
  for (std::size_t i = 0; i < flanges.size(); ++i) {
    CentreObservation o;
    o.flange = flanges[i];
    o.circle_centre = {centres_sensor[i].x(), centres_sensor[i].z()};
    o.offset_mm = centres_sensor[i].y();
    obs.push_back(o);
    signs.push_back(1);
  }
  return SignEvaluator(obs).evaluate_all(signs);
}

LinearHandEye rigid_hand_eye(const std::vector<Eigen::Isometry3d>& flanges,
                             const std::vector<Eigen::Vector3d>& centres_sensor,
                             const std::vector<Eigen::Matrix3d>& starts) {
  std::vector<CentreObservation> obs;
  for (std::size_t i = 0; i < flanges.size(); ++i) {
    CentreObservation o;
    o.flange = flanges[i];
    o.circle_centre = {centres_sensor[i].x(), centres_sensor[i].z()};
    o.offset_mm = centres_sensor[i].y();
    obs.push_back(o);
  }
  const std::vector<int> signs(obs.size(), 1);
  std::vector<std::size_t> members(obs.size());
  std::iota(members.begin(), members.end(), std::size_t{0});
  std::vector<Eigen::Matrix3d> from = starts;
  if (from.empty()) {
    from = cube_rotations();
    if (obs.size() >= 5) from.push_back(SignEvaluator(obs).evaluate_all(signs).hand_eye.rotation());
  }
  const RigidFit best = rigid_fit_multistart(obs, signs, members, from);
  LinearHandEye out;
  out.hand_eye.linear() = best.r;
  out.hand_eye.translation() = best.t;
  out.sphere_centre_base = best.c;
  out.cost_mm2 = best.cost;
  return out;
}

SignSearchResult search_signs(const CentresProblem& problem) {
  const auto& obs = problem.observations;
  const std::size_t n = obs.size();
  if (n < 5) {
    SignSearchResult out;
    out.reason = std::to_string(n) + " sphere centres, need at least 5 for the linear seed";
    return out;
  }
  std::vector<int> signs(n, 0);
  std::vector<std::size_t> order, unknown;
  for (std::size_t i = 0; i < n; ++i) {
    if (obs[i].y_sign != 0) {
      signs[i] = obs[i].y_sign > 0 ? 1 : -1;
      order.push_back(i);
    } else {
      unknown.push_back(i);
    }
  }
  // The known signs, then well-spread poses up to the first fitted depth (their rigid fit is a
  // tight bound early); from there each node picks its most decisive pose.
  if (!unknown.empty()) {
    for (auto i : spread_subset(obs, unknown, unknown.size())) {
      if (order.size() >= 5) break;
      order.push_back(i);
    }
  }
  SignSearchResult out = SignBranchAndBound(problem, order, signs).run();
  out.ok = !out.candidates.empty();
  if (!out.ok) {
    out.reason = "the rigid fit has no finite solution for any sign assignment";
    return out;
  }
  out.signs = out.candidates.front().signs;
  out.best_cost_mm2 = out.candidates.front().cost_mm2;
  out.next_best_cost_mm2 = std::numeric_limits<double>::infinity();
  if (out.candidates.size() > 1) {
    out.next_best_signs = out.candidates[1].signs;
    out.next_best_cost_mm2 = out.candidates[1].cost_mm2;
  }
  return out;
}

CentresResult solve_from_centres(const CentresProblem& problem) {
  CentresResult out;
  out.signs = search_signs(problem);
  if (!out.signs.ok) {
    out.reason = out.signs.reason;
    return out;
  }
  const auto& obs = problem.observations;
  const std::size_t n = obs.size();
  const SignCandidate& seed = out.signs.candidates.front();

  Eigen::Quaterniond q0(seed.hand_eye.rotation());
  double q[4] = {q0.w(), q0.x(), q0.y(), q0.z()};
  double t[3] = {seed.hand_eye.translation().x(), seed.hand_eye.translation().y(), seed.hand_eye.translation().z()};
  double c[3] = {seed.sphere_centre_base.x(), seed.sphere_centre_base.y(), seed.sphere_centre_base.z()};
  double radius[1] = {problem.sphere_radius_mm};

  // Robust scale from the seed's residuals: a bad pose should not drag the others.
  std::vector<double> seed_residuals;
  for (std::size_t i = 0; i < n; ++i) {
    seed_residuals.push_back(
        (obs[i].flange * (seed.hand_eye * centre_of(obs[i], out.signs.signs[i])) - seed.sphere_centre_base).norm());
  }
  const double huber = std::max(0.05, 3.0 * median(seed_residuals));

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem ceres_problem(problem_options);
  for (std::size_t i = 0; i < n; ++i) {
    auto* cost = new ceres::AutoDiffCostFunction<CentreCost, 3, 4, 3, 3, 1>(
        new CentreCost{obs[i].flange.rotation(), obs[i].flange.translation(), obs[i], out.signs.signs[i]});
    ceres_problem.AddResidualBlock(cost, new ceres::HuberLoss(huber), q, t, c, radius);
  }
  ceres_problem.SetManifold(q, new ceres::QuaternionManifold);
  const bool radius_free =
      problem.fit_radius && std::any_of(obs.begin(), obs.end(), [](const auto& o) { return o.circle_radius_mm > 0.0; });
  if (!radius_free) ceres_problem.SetParameterBlockConstant(radius);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 100;
  options.function_tolerance = 1e-12;
  options.gradient_tolerance = 1e-14;
  options.parameter_tolerance = 1e-12;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &ceres_problem, &summary);
  out.converged = summary.termination_type == ceres::CONVERGENCE;

  const Eigen::Quaterniond qx(q[0], q[1], q[2], q[3]);
  out.hand_eye = Eigen::Isometry3d::Identity();
  out.hand_eye.linear() = qx.normalized().toRotationMatrix();
  out.hand_eye.translation() = Eigen::Vector3d(t[0], t[1], t[2]);
  out.sphere_centre_base = Eigen::Vector3d(c[0], c[1], c[2]);
  out.sphere_radius_mm = radius[0];
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d p = centre_of(obs[i], out.signs.signs[i]);
    if (radius_free && obs[i].circle_radius_mm > 0.0) {
      p.y() = out.signs.signs[i] *
              std::sqrt(std::max(radius[0] * radius[0] - obs[i].circle_radius_mm * obs[i].circle_radius_mm, 0.0));
    }
    out.centres_sensor.push_back(p);
    out.centres_base.push_back(obs[i].flange * (out.hand_eye * p));
    sum_sq += (out.centres_base.back() - out.sphere_centre_base).squaredNorm();
  }
  const double dof = 3.0 * static_cast<double>(n) - (radius_free ? 10.0 : 9.0);
  out.variance_factor = dof > 0 ? sum_sq / dof : std::numeric_limits<double>::infinity();

  ceres::Covariance::Options cov_options;
  cov_options.algorithm_type = ceres::DENSE_SVD;
  cov_options.num_threads = 1;
  ceres::Covariance covariance(cov_options);
  std::vector<std::pair<const double*, const double*>> blocks{{q, q}, {q, t}, {t, t}, {c, c}};
  if (radius_free) blocks.emplace_back(radius, radius);
  if (dof > 0 && covariance.Compute(blocks, &ceres_problem)) {
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> tangent;
    covariance.GetCovarianceMatrixInTangentSpace({q, t}, tangent.data());
    // Ceres' quaternion tangent is half the rotation vector (Plus = [cos|d|, sin|d| d/|d|] * q).
    Eigen::Matrix<double, 6, 6> scale = Eigen::Matrix<double, 6, 6>::Identity();
    scale.topLeftCorner<3, 3>() *= 2.0;
    out.uncertainty = describe_uncertainty(out.variance_factor * scale * tangent * scale);
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> cc;
    covariance.GetCovarianceBlock(c, c, cc.data());
    out.sphere_centre_covariance = out.variance_factor * cc;
    if (radius_free) {
      double rr = 0.0;
      covariance.GetCovarianceBlock(radius, radius, &rr);
      out.sphere_radius_std_mm = std::sqrt(std::max(out.variance_factor * rr, 0.0));
    }
  }
  out.ok = true;
  return out;
}

}  // namespace handeye::calib
