// Never a confident wrong X: the plausibility gate and its diagnosis of the usual mistakes, few
// and narrowly spread poses over many seeds, and the tolerance verdict.
#include "handeye/calib/abb_pose.h"
#include "handeye/calib/calibration.h"
#include "synthetic_cell.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <functional>
#include <random>

namespace handeye::calib {
namespace {

using synthetic::Capture;
using testing::rotation_error_deg;
using testing::translation_error_mm;

Capture capture_of(std::size_t poses, std::uint32_t seed, double tilt_min = 15.0, double tilt_max = 30.0,
                   double yaw_span = 180.0) {
  synthetic::Scene scene;
  synthetic::PosePlan plan;
  plan.count = poses;
  plan.seed = seed;
  plan.tilt_min_deg = tilt_min;
  plan.tilt_max_deg = tilt_max;
  plan.yaw_span_deg = yaw_span;
  return synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan), synthetic::default_hand_eye(),
                            synthetic::RobotNoise{0.01, 0.005}, 2, seed + 100);
}

double norm3(const std::array<double, 3>& v) {
  return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

TEST(Plausibility, CorrectDataFitsTheNoiseModel) {
  const Capture cap = capture_of(12, 3);
  const CalibrationResult r = calibrate(cap.dataset, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_TRUE(r.plausibility.plausible);
  EXPECT_GT(r.plausibility.residual_ratio, 0.3);
  EXPECT_LT(r.plausibility.residual_ratio, 2.0);
  EXPECT_GT(r.plausibility.centre_ratio, 0.1);
  EXPECT_LT(r.plausibility.centre_ratio, 2.0);
  EXPECT_TRUE(r.diagnosis.empty());
}

struct MistakeCase {
  const char* name;
  std::function<void(Dataset&)> make;
  const char* named;  // in the reason
};

TEST(Plausibility, UsualMistakesAreRefusedAndNamed) {
  const auto each_flange = [](Dataset& d, const std::function<Eigen::Isometry3d(const Eigen::Isometry3d&)>& f) {
    for (auto& p : d.poses) p.flange = f(p.flange);
  };
  // Written [x y z w], read as ABB's [w x y z].
  const auto xyzw = [](const Eigen::Isometry3d& b) {
    const auto q = abb_quaternion(b);
    return isometry_from_abb(abb_position(b), {q[1], q[2], q[3], q[0]});
  };
  const auto metres = [](const Eigen::Isometry3d& b) {
    Eigen::Isometry3d out = b;
    out.translation() /= 1000.0;
    return out;
  };
  const std::vector<MistakeCase> cases{
      {"x y z w", [&](Dataset& d) { each_flange(d, xyzw); }, "quaternions look like x y z w order"},
      {"metres", [&](Dataset& d) { each_flange(d, metres); }, "positions look like metres"},
      {"diameter", [](Dataset& d) { d.sphere_radius_mm *= 2.0; }, "radius looks like a diameter"},
      {"inverted",
       [&](Dataset& d) { each_flange(d, [](const Eigen::Isometry3d& b) { return Eigen::Isometry3d(b.inverse()); }); },
       "flange poses look inverted"},
  };
  const Capture cap = capture_of(8, 5);
  for (const auto& c : cases) {
    Dataset d = cap.dataset;
    c.make(d);
    const CalibrationResult r = calibrate(d, {});
    EXPECT_EQ(r.status, CalibrationStatus::implausible) << c.name << ": " << to_string(r.status) << " " << r.reason;
    EXPECT_TRUE(r.rejected()) << c.name;
    EXPECT_FALSE(r.plausibility.plausible) << c.name;
    ASSERT_FALSE(r.diagnosis.empty()) << c.name;
    EXPECT_TRUE(r.diagnosis.front().explains) << c.name << ": " << r.reason;
    EXPECT_NE(r.reason.find(c.named), std::string::npos) << c.name << ": " << r.reason;
  }
}

// Five poses (the 15-unknown linear system exactly determined) and narrow spreads, over seeds:
// accepted means the signs are the true ones and the error within 3x the claimed 1-sigma. Solved
// once, accepting a 1-sigma beyond the tolerance: the verdict says whether the default would have
// refused (the refusal itself is tested below).
TEST(Trust, FewOrNarrowPosesNeverGiveAConfidentWrongX) {
  struct Set {
    std::size_t poses;
    double tilt_min, tilt_max, yaw_span;
  };
  int accepted = 0, within = 0;
  for (const Set& set : {Set{5, 15, 30, 180}, Set{5, 2, 5, 5}, Set{15, 3, 8, 10}}) {
    for (std::uint32_t seed = 1; seed <= 4; ++seed) {
      const Capture cap = capture_of(set.poses, seed, set.tilt_min, set.tilt_max, set.yaw_span);
      CalibrationOptions options;
      options.accept_beyond_tolerance = true;
      const CalibrationResult r = calibrate(cap.dataset, options);
      const std::string what = std::to_string(set.poses) + " poses, tilts up to " + std::to_string(set.tilt_max) +
                               ", seed " + std::to_string(seed);
      if (!r.ok()) {
        EXPECT_TRUE(r.status == CalibrationStatus::ambiguous || r.status == CalibrationStatus::degenerate)
            << what << ": " << r.reason;
        continue;
      }
      ++accepted;
      for (std::size_t i = 0; i < cap.dataset.poses.size(); ++i) {
        EXPECT_EQ(r.poses[i].y_sign, cap.true_centres_sensor[i].y() > 0 ? 1 : -1) << what << ", pose " << i;
      }
      EXPECT_LT(translation_error_mm(r.hand_eye, cap.hand_eye), 3.0 * norm3(r.uncertainty.position_std_mm)) << what;
      EXPECT_LT(rotation_error_deg(r.hand_eye, cap.hand_eye), 3.0 * norm3(r.uncertainty.rotation_std_deg)) << what;
      const CalibrationOptions defaults;
      const bool inside = r.verdict.position_std_mm <= defaults.tolerance.position_mm &&
                          r.verdict.rotation_std_deg <= defaults.tolerance.rotation_deg;
      EXPECT_EQ(r.verdict.within, inside) << what;
      EXPECT_EQ(!r.warnings.empty() && r.warnings.back().find("accepted as asked") != std::string::npos, !inside)
          << what;
      within += inside ? 1 : 0;
    }
  }
  EXPECT_GT(accepted, 9);
  EXPECT_GT(within, 2);             // some would be accepted by default,
  EXPECT_LT(within, accepted - 2);  // and some refused
}

// Five given centres within a few degrees, small cut offsets, 0.2 mm of noise: two sign
// assignments fit about equally well with X far apart. Refused, with the other X, even when a
// 1-sigma beyond the tolerance would be accepted.
TEST(Trust, CloseSignAssignmentsWithDifferentXAreRefused) {
  int ambiguous = 0;
  for (std::uint32_t seed : {5u, 13u}) {
    synthetic::Scene scene;
    synthetic::PosePlan plan;
    plan.count = 5;
    plan.seed = seed;
    plan.tilt_min_deg = 2.0;
    plan.tilt_max_deg = 5.0;
    plan.yaw_span_deg = 5.0;
    plan.offset_min_fraction = 0.1;
    plan.offset_max_fraction = 0.3;
    const Eigen::Isometry3d x = synthetic::default_hand_eye();
    std::mt19937 rng(seed);
    std::normal_distribution<double> gauss(0.0, 0.2);
    Dataset d;
    for (const auto& sensor : synthetic::plan_sensor_poses(scene, plan)) {
      DatasetPose p;
      p.flange = sensor * x.inverse();
      p.sphere_centre_sensor_mm = Eigen::Vector3d(sensor.inverse() * scene.sphere_centre_base +
                                                  Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)));
      d.poses.push_back(p);
    }
    CalibrationOptions options;
    options.method = Method::centres;
    options.accept_beyond_tolerance = true;
    const CalibrationResult r = calibrate(d, options);
    ASSERT_EQ(r.status, CalibrationStatus::ambiguous)
        << "seed " << seed << ": " << to_string(r.status) << " " << r.reason;
    ++ambiguous;
    EXPECT_TRUE(r.rejected());
    ASSERT_TRUE(r.rival.has_value());
    EXPECT_NE(r.rival->signs, r.sign_search.signs);
    EXPECT_GT(translation_error_mm(r.rival->hand_eye, r.sign_search.candidates.front().hand_eye),
              norm3(r.uncertainty.position_std_mm));
    EXPECT_NE(r.reason.find("two sign assignments fit about equally well"), std::string::npos) << r.reason;
  }
  EXPECT_EQ(ambiguous, 2);
}

TEST(Trust, NarrowSpreadIsRefusedWithTheRemedyUnlessAccepted) {
  const Capture cap = capture_of(5, 2, 2.0, 5.0, 5.0);
  const CalibrationResult r = calibrate(cap.dataset, {});
  ASSERT_EQ(r.status, CalibrationStatus::beyond_tolerance) << r.reason;
  EXPECT_TRUE(r.rejected());
  EXPECT_FALSE(r.verdict.within);
  EXPECT_NE(r.observability.level, ObservabilityLevel::good);
  EXPECT_LT(r.verdict.orientation_span_deg, 15.0);
  EXPECT_NE(r.reason.find("the orientations span only"), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("add tilts of 15-30 deg about two axes"), std::string::npos) << r.reason;
  CalibrationOptions accept;
  accept.accept_beyond_tolerance = true;
  const CalibrationResult a = calibrate(cap.dataset, accept);
  ASSERT_TRUE(a.ok()) << a.reason;
  ASSERT_FALSE(a.warnings.empty());
  EXPECT_NE(a.warnings.back().find("accepted as asked"), std::string::npos) << a.warnings.back();
  // A looser tolerance accepts it without being asked.
  CalibrationOptions loose;
  loose.tolerance = {10.0, 10.0};
  EXPECT_TRUE(calibrate(cap.dataset, loose).ok());
}

}  // namespace
}  // namespace handeye::calib
