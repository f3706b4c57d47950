// The reference method: linear seed, sign search (exhaustive and for 40 poses), refinement.
#include "handeye/calib/centres_solver.h"
#include "synthetic_cell.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace handeye::calib {
namespace {

using testing::rotation_error_deg;
using testing::translation_error_mm;

struct Truth {
  CentresProblem problem;
  std::vector<int> signs;
  Eigen::Isometry3d hand_eye;
  Eigen::Vector3d centre;
};

// Exact centres (plus optional noise) from planned poses; signs hidden.
Truth make(std::size_t poses, std::uint32_t seed, double noise_mm = 0.0) {
  synthetic::Scene scene;
  synthetic::PosePlan plan;
  plan.count = poses;
  plan.seed = seed;
  Truth t;
  t.hand_eye = synthetic::default_hand_eye();
  t.centre = scene.sphere_centre_base;
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (const auto& sensor : synthetic::plan_sensor_poses(scene, plan)) {
    const Eigen::Vector3d p = sensor.inverse() * scene.sphere_centre_base;
    CentreObservation o;
    o.flange = sensor * t.hand_eye.inverse();
    o.circle_centre = {p.x() + noise_mm * gauss(rng), p.z() + noise_mm * gauss(rng)};
    o.offset_mm = std::abs(p.y()) + noise_mm * gauss(rng);
    t.signs.push_back(p.y() > 0 ? 1 : -1);
    t.problem.observations.push_back(o);
  }
  return t;
}

TEST(CentresSolver, LinearSeedIsExactOnExactCentres) {
  const Truth t = make(8, 1);
  std::vector<Eigen::Isometry3d> flanges;
  std::vector<Eigen::Vector3d> centres;
  for (std::size_t i = 0; i < t.signs.size(); ++i) {
    const auto& o = t.problem.observations[i];
    flanges.push_back(o.flange);
    centres.emplace_back(o.circle_centre.x(), t.signs[i] * o.offset_mm, o.circle_centre.y());
  }
  const LinearHandEye x = linear_hand_eye(flanges, centres);
  EXPECT_LT(translation_error_mm(x.hand_eye, t.hand_eye), 1e-6);
  EXPECT_LT(rotation_error_deg(x.hand_eye, t.hand_eye), 1e-6);
  EXPECT_LT((x.sphere_centre_base - t.centre).norm(), 1e-6);
  EXPECT_LT(x.cost_mm2, 1e-10);
}

TEST(CentresSolver, SignSearchFindsTheTrueSigns) {
  const Truth t = make(10, 2, 0.01);
  const SignSearchResult s = search_signs(t.problem);
  ASSERT_TRUE(s.ok) << s.reason;
  EXPECT_TRUE(s.exhaustive);
  EXPECT_LT(s.assignments_evaluated, 1024u);  // pruned
  EXPECT_EQ(s.signs, t.signs);
  EXPECT_GT(s.next_best_cost_mm2, 100.0 * s.best_cost_mm2);
  EXPECT_NE(s.next_best_signs, s.signs);
}

TEST(CentresSolver, FortyPosesSignsFoundByAPrunedSearch) {
  const Truth t = make(40, 3, 0.01);
  const SignSearchResult s = search_signs(t.problem);
  ASSERT_TRUE(s.ok) << s.reason;
  EXPECT_TRUE(s.exhaustive);
  EXPECT_LT(s.assignments_evaluated, 2000u);
  EXPECT_EQ(s.signs, t.signs);
  EXPECT_GT(s.next_best_cost_mm2, 10.0 * s.best_cost_mm2);
}

TEST(CentresSolver, KnownSignsAreKept) {
  Truth t = make(9, 4, 0.005);
  for (std::size_t i = 0; i < t.signs.size(); i += 2) t.problem.observations[i].y_sign = t.signs[i];
  const SignSearchResult s = search_signs(t.problem);
  ASSERT_TRUE(s.ok);
  EXPECT_EQ(s.signs, t.signs);
  for (const auto& c : s.candidates) {
    for (std::size_t i = 0; i < t.signs.size(); i += 2) EXPECT_EQ(c.signs[i], t.signs[i]);
  }
}

// The refined rigid cost of every assignment, by brute force: each fitted to convergence from the
// true rotation and from 12 random ones, separately, and from the search's own default starts.
std::vector<std::pair<double, std::vector<int>>> every_assignment(const Truth& t) {
  const std::size_t n = t.signs.size();
  std::vector<std::pair<double, std::vector<int>>> all;
  std::vector<Eigen::Isometry3d> flanges;
  for (const auto& o : t.problem.observations) flanges.push_back(o.flange);
  std::vector<Eigen::Matrix3d> starts{t.hand_eye.rotation()};
  std::mt19937 rng(99);
  std::normal_distribution<double> gauss(0.0, 1.0);
  while (starts.size() < 13) {
    starts.push_back(
        Eigen::Quaterniond(gauss(rng), gauss(rng), gauss(rng), gauss(rng)).normalized().toRotationMatrix());
  }
  for (std::uint64_t bits = 0; bits < (std::uint64_t{1} << n); ++bits) {
    std::vector<int> signs(n);
    std::vector<Eigen::Vector3d> centres;
    for (std::size_t i = 0; i < n; ++i) {
      signs[i] = (bits >> i) & 1 ? -1 : 1;
      const auto& o = t.problem.observations[i];
      centres.emplace_back(o.circle_centre.x(), signs[i] * o.offset_mm, o.circle_centre.y());
    }
    double cost = rigid_hand_eye(flanges, centres).cost_mm2;
    for (const auto& start : starts) cost = std::min(cost, rigid_hand_eye(flanges, centres, {start}).cost_mm2);
    all.emplace_back(cost, signs);
  }
  std::sort(all.begin(), all.end());
  return all;
}

// The pruning keeps what refining every assignment finds: the same lowest assignments with the
// same costs, for 5 poses (the linear system exactly determined) and for narrow spreads (7 poses:
// 128 assignments, each fitted 14 times, keeps the test short under the sanitizers).
TEST(CentresSolver, PrunedSearchKeepsTheLowestRefinedAssignments) {
  struct Case {
    std::size_t poses;
    double tilt_min, tilt_max;
    std::uint32_t seed;
  };
  for (const Case& c : {Case{5, 15, 30, 1}, Case{5, 2, 5, 2}, Case{7, 3, 8, 5}}) {
    synthetic::Scene scene;
    synthetic::PosePlan plan;
    plan.count = c.poses;
    plan.seed = c.seed;
    plan.tilt_min_deg = c.tilt_min;
    plan.tilt_max_deg = c.tilt_max;
    Truth t;
    t.hand_eye = synthetic::default_hand_eye();
    std::mt19937 rng(c.seed);
    std::normal_distribution<double> gauss(0.0, 0.02);
    for (const auto& sensor : synthetic::plan_sensor_poses(scene, plan)) {
      const Eigen::Vector3d p = sensor.inverse() * scene.sphere_centre_base;
      CentreObservation o;
      o.flange = sensor * t.hand_eye.inverse();
      o.circle_centre = {p.x() + gauss(rng), p.z() + gauss(rng)};
      o.offset_mm = std::abs(p.y()) + gauss(rng);
      t.signs.push_back(p.y() > 0 ? 1 : -1);
      t.problem.observations.push_back(o);
    }
    const SignSearchResult s = search_signs(t.problem);
    ASSERT_TRUE(s.ok) << s.reason;
    EXPECT_TRUE(s.exhaustive);
    const auto all = every_assignment(t);
    ASSERT_EQ(s.candidates.size(), t.problem.keep_candidates);
    for (std::size_t k = 0; k < s.candidates.size(); ++k) {
      EXPECT_NEAR(s.candidates[k].cost_mm2, all[k].first, 1e-9 + 1e-6 * all[k].first)
          << c.poses << " poses, seed " << c.seed << ", rank " << k;
    }
    EXPECT_EQ(s.signs, all.front().second) << c.poses << " poses, seed " << c.seed;
    EXPECT_DOUBLE_EQ(s.next_best_cost_mm2, s.candidates[1].cost_mm2);
    // The truth is among the kept assignments (the noise is small against the sign's effect).
    bool kept = false;
    for (const auto& cand : s.candidates) kept = kept || cand.signs == t.signs;
    EXPECT_TRUE(kept) << c.poses << " poses, seed " << c.seed;
  }
}

TEST(CentresSolver, RefinementRecoversXAndClaimsAnHonestSigma) {
  const Truth t = make(15, 5, 0.01);
  const CentresResult r = solve_from_centres(t.problem);
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_TRUE(r.converged);
  const auto& u = r.uncertainty;
  ASSERT_TRUE(u.valid);
  const double pos_sigma =
      std::sqrt(u.position_std_mm[0] * u.position_std_mm[0] + u.position_std_mm[1] * u.position_std_mm[1] +
                u.position_std_mm[2] * u.position_std_mm[2]);
  EXPECT_LT(translation_error_mm(r.hand_eye, t.hand_eye), 4.0 * pos_sigma);
  EXPECT_LT(pos_sigma, 0.2);
  EXPECT_NEAR(std::sqrt(r.variance_factor), 0.01, 0.005);
  EXPECT_EQ(r.centres_base.size(), 15u);
}

TEST(CentresSolver, TooFewCentresRefused) {
  const Truth t = make(4, 6);
  const CentresResult r = solve_from_centres(t.problem);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.reason.find("at least 5"), std::string::npos);
}

}  // namespace
}  // namespace handeye::calib
