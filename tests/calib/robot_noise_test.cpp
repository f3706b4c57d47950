// The robot's effective pose noise estimated from the run, the leave-one-pose-out jackknife, and
// the claim (per axis the larger of the two 1-sigmas) against the real error over seeds: a robot
// noisier than stated (2x, 5x, 10x, white) and pose errors with structure (a joint offset whose
// effect depends on the pose), and the well-specified case.
#include "handeye/calib/calibration.h"
#include "handeye/calib/jackknife.h"
#include "handeye/calib/pose_structure.h"
#include "handeye/calib/verify.h"
#include "support/sanitizers.h"
#include "synthetic_cell.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>
#include <random>

namespace handeye::calib {
namespace {

using synthetic::Capture;
using testing::rotation_error_deg;
using testing::translation_error_mm;

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
constexpr RobotRepeatability kStated{0.01, 0.005};
constexpr int kSeeds = 16;
// Joint offsets large enough that every run sees them.
const synthetic::StructuredRobotError kLargeJointOffsets{.joint2_offset_deg = 0.15, .joint3_offset_deg = -0.1};

Capture capture_for(std::uint32_t seed, synthetic::RobotNoise robot) {
  synthetic::Scene scene;
  synthetic::PosePlan plan;
  plan.count = 15;
  plan.seed = seed;
  return synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan), synthetic::default_hand_eye(), robot, 2,
                            seed + 500);
}

double norm3(const std::array<double, 3>& v) {
  return std::hypot(v[0], v[1], v[2]);
}

struct Honesty {
  double error_t_sq = 0, error_r_sq = 0, claim_t_sq = 0, claim_r_sq = 0, cov_t_sq = 0, cov_r_sq = 0;
  double plain_error_t_sq = 0, plain_claim_t_sq = 0;  // the runs solved with the white model
  double used_pos = 0, used_rot = 0;
  int n = 0;
  int structured = 0;  // runs whose corrections were found to follow the pose clearly (said in words)
  int modelled = 0;    // runs solved with the structure in the model (a quieter test)
  int said = 0;        // warnings that said so
  void add(const CalibrationResult& r, const Capture& cap) {
    const bool warned = r.pose_structure.structured;
    structured += warned ? 1 : 0;
    modelled += r.structured_error.applied ? 1 : 0;
    for (const auto& w : r.warnings) said += w.find("the flange pose corrections follow the pose") == 0 ? 1 : 0;
    const double e_t = std::pow(translation_error_mm(r.hand_eye, cap.hand_eye), 2);
    const double c_t = std::pow(norm3(r.claimed.position_std_mm), 2);
    if (!r.structured_error.applied) plain_error_t_sq += e_t, plain_claim_t_sq += c_t;
    error_t_sq += e_t;
    claim_t_sq += c_t;
    error_r_sq += std::pow(rotation_error_deg(r.hand_eye, cap.hand_eye), 2);
    claim_r_sq += std::pow(norm3(r.claimed.rotation_std_deg), 2);
    cov_t_sq += std::pow(norm3(r.uncertainty.position_std_mm), 2);
    cov_r_sq += std::pow(norm3(r.uncertainty.rotation_std_deg), 2);
    used_pos += r.robot_noise.used.position_mm;
    used_rot += r.robot_noise.used.rotation_deg;
    ++n;
  }
  double rms_t() const { return std::sqrt(error_t_sq / n); }
  double rms_r() const { return std::sqrt(error_r_sq / n); }
  double ratio_t() const { return std::sqrt(error_t_sq / claim_t_sq); }  // real error / claimed
  double ratio_r() const { return std::sqrt(error_r_sq / claim_r_sq); }
  double plain_ratio_t() const { return plain_claim_t_sq > 0 ? std::sqrt(plain_error_t_sq / plain_claim_t_sq) : 0.0; }
  double covariance_ratio_t() const { return std::sqrt(error_t_sq / cov_t_sq); }
  double covariance_ratio_r() const { return std::sqrt(error_r_sq / cov_r_sq); }
  void print(const char* label) const {
    std::cout << label << ": RMS error " << rms_t() << " mm " << rms_r() << " deg; claimed "
              << std::sqrt(claim_t_sq / n) << " mm " << std::sqrt(claim_r_sq / n) << " deg; error/claimed " << ratio_t()
              << " " << ratio_r() << "; error/white covariance " << covariance_ratio_t() << " " << covariance_ratio_r()
              << "; mean robot sigma used " << used_pos / n << " mm " << used_rot / n
              << " deg; corrections follow the pose in " << structured << " of " << n << ", modelled in " << modelled
              << " (translation error/claimed where not: " << plain_ratio_t() << ")\n";
  }
};

struct Case {
  double noise_factor = 1.0;      // white robot noise, times the stated
  double joint_offset_deg = 0.0;  // joints 2 and 3 offsets ~ N(0, this)
  double sag_deg = 0.0;           // sag gain ~ N(0, this)
  int seeds = kSeeds;
  bool model_pose_structure = true;
};

// The figures over seeds are statistics of the arithmetic, which a sanitizer does not change; what
// a sanitizer build checks is the code each run goes through. So under one the same runs go
// through it for the first few seeds only (the whole count took ~15 minutes under ASan + UBSan),
// and the statistics are asserted in the build without, which runs every seed.
constexpr int kSeedsUnderASanitizer = 3;
constexpr bool kStatisticsAsserted = !handeye::testing::kSlowSanitizer;

int seeds_run(int seeds) {
  return handeye::testing::kSlowSanitizer ? std::min(seeds, kSeedsUnderASanitizer) : seeds;
}

Honesty over_seeds(const Case& c) {
  Honesty h;
  for (int k = 0; k < seeds_run(c.seeds); ++k) {
    const auto seed = static_cast<std::uint32_t>(31 + k);
    const synthetic::RobotNoise robot{c.noise_factor * kStated.position_mm, c.noise_factor * kStated.rotation_deg};
    Capture cap = capture_for(seed, robot);
    if (c.joint_offset_deg > 0.0)
      synthetic::apply_structured_error(cap, synthetic::random_joint_offsets(c.joint_offset_deg, seed));
    if (c.sag_deg > 0.0) synthetic::apply_structured_error(cap, synthetic::random_sag(c.sag_deg, seed));
    CalibrationOptions options;
    options.robot = kStated;
    options.model_pose_structure = c.model_pose_structure;
    options.accept_beyond_tolerance = true;  // judged here on honesty, not on the tolerance
    const CalibrationResult r = calibrate(cap.dataset, options);
    EXPECT_TRUE(r.ok()) << "seed " << seed << ": " << r.reason;
    if (r.ok()) h.add(r, cap);
  }
  return h;
}

Honesty over_seeds(double noise_factor) {
  return over_seeds(Case{noise_factor});
}

void expect_honest(const Honesty& h, int seeds = kSeeds) {
  ASSERT_GE(h.n, seeds_run(seeds) - 1);
  if (!kStatisticsAsserted) return;
  EXPECT_GT(h.ratio_t(), 1.0 / 1.5);
  EXPECT_LT(h.ratio_t(), 1.5);
  EXPECT_GT(h.ratio_r(), 1.0 / 1.5);
  EXPECT_LT(h.ratio_r(), 1.5);
}

class NoisierRobot : public ::testing::TestWithParam<double> {};

TEST_P(NoisierRobot, ClaimedOneSigmaMatchesTheRealError) {
  const double factor = GetParam();
  const Honesty h = over_seeds(factor);
  h.print(("white robot noise " + std::to_string(factor) + "x the stated").c_str());
  expect_honest(h);
  if (!kStatisticsAsserted) return;
  // The estimate finds the noise (isotropic, per group) to within a third.
  EXPECT_NEAR(h.used_pos / h.n, factor * kStated.position_mm, factor * kStated.position_mm / 3.0);
  EXPECT_NEAR(h.used_rot / h.n, factor * kStated.rotation_deg, factor * kStated.rotation_deg / 3.0);
  // White errors do not follow the pose, whatever their size: no warning of structure, and the
  // quieter test that models it passes at about its level (5 %).
  EXPECT_LE(h.structured, 1);
  EXPECT_LE(h.modelled, 3);
}

INSTANTIATE_TEST_SUITE_P(Factors, NoisierRobot, ::testing::Values(2.0, 5.0, 10.0));

// Structured pose errors on top of the stated white noise, 32 seeds: where the corrections follow
// the pose, X is solved with the structure in the model. The claim is honest, and X is more
// accurate than the white model's (which claimed too little in translation, 1.2-1.7x).
constexpr int kStructuredSeeds = 32;

void expect_structure_modelled(const Case& c, const char* label) {
  const Honesty h = over_seeds(c);
  h.print(label);
  expect_honest(h, c.seeds);
  Case white = c;
  white.model_pose_structure = false;
  const Honesty w = over_seeds(white);
  w.print((std::string(label) + ", the white model's X").c_str());
  EXPECT_EQ(w.modelled, 0);
  if (!kStatisticsAsserted) return;
  // Most runs model the structure (with the white noise on top, not all: a small draw hides in
  // it), and those where it is clear say so.
  EXPECT_GE(3 * h.modelled, 2 * h.n);
  EXPECT_GE(h.modelled, h.structured);
  EXPECT_GE(h.structured, h.n / 3);
  EXPECT_EQ(h.said, h.structured);
  // Where it is not modelled, the white model's claim stays within 1.5x.
  EXPECT_LT(h.plain_ratio_t(), 1.5);
  EXPECT_LT(h.rms_r(), 0.8 * w.rms_r());
  EXPECT_LT(h.rms_t(), 1.05 * w.rms_t());
}

TEST(RobotNoise, JointOffsetErrorIsModelledAndClaimedHonestly) {
  expect_structure_modelled({.joint_offset_deg = 0.05, .seeds = kStructuredSeeds},
                            "joint 2 and 3 offsets ~ N(0, 0.05 deg) + the stated white noise");
}

TEST(RobotNoise, SagErrorIsModelledAndClaimedHonestly) {
  expect_structure_modelled({.sag_deg = 0.02, .seeds = kStructuredSeeds},
                            "tilt-dependent sag, gain ~ N(0, 0.02 deg) + the stated white noise");
}

TEST(PoseStructure, CorrectionsThatAreAFunctionOfThePoseAreStructured) {
  // Twelve poses tilted and placed differently; corrections either drawn white, or a linear
  // function of the tilt (a sag) plus a little white noise.
  std::mt19937 rng(5);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PoseStructureProblem white, sag;
  for (int i = 0; i < 12; ++i) {
    Eigen::Isometry3d b = Eigen::Isometry3d::Identity();
    const Eigen::Vector3d axis(std::cos(0.9 * i), std::sin(0.9 * i), 0.0);
    b.linear() = Eigen::AngleAxisd((15.0 + 1.2 * i) * kRadPerDeg, axis).toRotationMatrix();
    b.translation() = Eigen::Vector3d(400.0 + 8.0 * gauss(rng), 8.0 * gauss(rng), 420.0 + 8.0 * gauss(rng));
    Eigen::Matrix<double, 6, 1> noise;
    for (int k = 0; k < 6; ++k) noise(k) = gauss(rng);
    noise.head<3>() *= 1e-4;
    noise.tail<3>() *= 0.01;
    const double tilt = b.rotation().col(2).x();
    Eigen::Matrix<double, 6, 1> structured = 0.2 * noise;
    structured.head<3>() += 3e-3 * tilt * Eigen::Vector3d::UnitY();
    structured.tail<3>() += 0.2 * tilt * Eigen::Vector3d::UnitX();
    for (auto* p : {&white, &sag}) p->flanges.push_back(b);
    white.corrections.push_back(noise);
    sag.corrections.push_back(structured);
  }
  const PoseStructureResult w = test_pose_structure(white);
  ASSERT_TRUE(w.tested);
  EXPECT_FALSE(w.structured) << w.position_f << " " << w.rotation_f;
  EXPECT_FALSE(w.significant) << w.position_p << " " << w.rotation_p;
  const PoseStructureResult s = test_pose_structure(sag);
  ASSERT_TRUE(s.tested);
  EXPECT_TRUE(s.structured);
  EXPECT_GT(s.position_explained, 0.9);
  EXPECT_GT(s.rotation_explained, 0.9);
  EXPECT_GT(s.position_f, 20.0);
  EXPECT_TRUE(s.significant);
  EXPECT_LT(s.position_p, 1e-6);
  const std::string sentence = pose_structure_sentence(s, true);
  EXPECT_EQ(sentence.find("the flange pose corrections follow the pose"), 0u) << sentence;
  // Too few poses to regress on six features: not tested, not structured.
  sag.flanges.resize(9);
  sag.corrections.resize(9);
  EXPECT_FALSE(test_pose_structure(sag).tested);
  EXPECT_FALSE(test_pose_structure(sag).structured);
}

TEST(RobotNoise, CentresMethodSaysWhyItDoesNotEstimateTheNoise) {
  const Capture cap = capture_for(43, {0.05, 0.025});
  CalibrationOptions options;
  options.method = Method::centres;
  options.robot = kStated;
  options.accept_beyond_tolerance = true;
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_FALSE(r.robot_noise.ran);
  EXPECT_EQ(r.robot_noise.used.position_mm, kStated.position_mm);
  EXPECT_EQ(r.robot_noise.not_estimated.find("the centres method has no per-pose corrections"), 0u)
      << r.robot_noise.not_estimated;
  EXPECT_FALSE(r.pose_structure.tested);
  // Its 1-sigma is scaled by its own residuals: with a robot 5x noisier than stated it is well
  // above what the stated repeatability alone would give (0.03 mm, 3D, on this plan).
  EXPECT_GT(norm3(r.uncertainty.position_std_mm), 0.06);
}

TEST(RobotNoise, WellSpecifiedRobotStaysHonestAndAtTheFloor) {
  const Honesty h = over_seeds(1.0);
  h.print("robot as stated");
  expect_honest(h);
  if (!kStatisticsAsserted) return;
  // The stated repeatability is the floor, and the run does not find much more.
  EXPECT_GE(h.used_pos / h.n, kStated.position_mm);
  EXPECT_LT(h.used_pos / h.n, 1.3 * kStated.position_mm);
  EXPECT_LT(h.used_rot / h.n, 1.3 * kStated.rotation_deg);
}

TEST(RobotNoise, EstimateAndSentenceAreReported) {
  const Capture cap = capture_for(41, {0.05, 0.025});
  CalibrationOptions options;
  options.robot = kStated;
  options.accept_beyond_tolerance = true;
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_TRUE(r.robot_noise.ran);
  EXPECT_EQ(r.robot_noise.stated.position_mm, kStated.position_mm);
  EXPECT_GT(r.robot_noise.estimated.position_mm, 2.0 * kStated.position_mm);
  EXPECT_GT(r.robot_noise.estimated.rotation_deg, 2.0 * kStated.rotation_deg);
  // The priors use the last estimate; the estimate of the last round moved by less than 5 %.
  EXPECT_NEAR(r.robot_noise.used.position_mm, r.robot_noise.estimated.position_mm,
              0.05 * r.robot_noise.used.position_mm);
  EXPECT_GT(r.robot_noise.position_redundancy, 1.0);
  EXPECT_GT(r.robot_noise.rotation_redundancy, 1.0);
  bool said = false;
  for (const auto& w : r.warnings)
    said = said || w.find("the robot's pose errors are larger than its repeatability") == 0;
  EXPECT_TRUE(said);
  EXPECT_TRUE(r.jackknife.valid);
  EXPECT_EQ(r.jackknife.solves, 15u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_GE(r.claimed.position_std_mm[k], r.uncertainty.position_std_mm[k]);
    EXPECT_GE(r.claimed.rotation_std_deg[k], r.uncertainty.rotation_std_deg[k]);
  }
  // The verdict judges the claim.
  EXPECT_EQ(r.verdict.position_std_mm,
            std::max({r.claimed.position_std_mm[0], r.claimed.position_std_mm[1], r.claimed.position_std_mm[2]}));
}

TEST(RobotNoise, PosesTakenAsExactWhenTheRobotIsStatedZero) {
  const Capture cap = capture_for(43, {});
  CalibrationOptions options;
  options.robot = {0.0, 0.0};
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_FALSE(r.robot_noise.ran);
  EXPECT_EQ(r.robot_noise.used.position_mm, 0.0);
  EXPECT_FALSE(r.robot_noise.not_estimated.empty());
}

TEST(RobotNoise, TheJackknifeOfAModelledRunTakesTheModelsStepWithOnePoseLess) {
  // Ten poses: the fewest the structure is tested on; each leave-one-out solve has nine, and must
  // still take the structured step, or the spread would be the step itself.
  synthetic::Scene scene;
  synthetic::PosePlan plan;
  plan.count = 10;
  plan.seed = 44;
  Capture cap = synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan), synthetic::default_hand_eye(),
                                   {0.01, 0.005}, 2, 544);
  synthetic::apply_structured_error(cap, kLargeJointOffsets);
  CalibrationOptions options;
  options.robot = kStated;
  options.accept_beyond_tolerance = true;
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  ASSERT_TRUE(r.structured_error.applied);
  ASSERT_TRUE(r.jackknife.valid);
  EXPECT_EQ(r.jackknife.solves, 10u);
  EXPECT_FALSE(r.claimed.jackknife_larger) << r.claimed.position_ratio << " " << r.claimed.rotation_ratio;
}

TEST(RobotNoise, JackknifeCanBeTurnedOff) {
  const Capture cap = capture_for(43, {0.01, 0.005});
  CalibrationOptions options;
  options.jackknife = false;
  const CalibrationResult r = calibrate(cap.dataset, options);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_FALSE(r.jackknife.valid);
  EXPECT_EQ(r.claimed.position_std_mm, r.uncertainty.position_std_mm);
}

TEST(Jackknife, SpreadIsTheJackknifeStandardDeviation) {
  // Leave-one-out solutions 0, +a, -a along flange x (translation) and about flange z (rotation):
  // var = (n-1)/n * sum (v - mean)^2 = 2/3 * 2 a^2.
  const Eigen::Isometry3d full = synthetic::default_hand_eye();
  std::vector<Eigen::Isometry3d> loo(3, full);
  const double a = 0.1, angle = 0.2 * kRadPerDeg;
  loo[1].translation().x() += a;
  loo[2].translation().x() -= a;
  loo[1].linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix() * full.rotation();
  loo[2].linear() = Eigen::AngleAxisd(-angle, Eigen::Vector3d::UnitZ()).toRotationMatrix() * full.rotation();
  const JackknifeResult j = jackknife_spread(full, loo, 0);
  ASSERT_TRUE(j.valid);
  EXPECT_NEAR(j.position_std_mm[0], std::sqrt(4.0 / 3.0) * a, 1e-12);
  EXPECT_NEAR(j.position_std_mm[1], 0.0, 1e-12);
  EXPECT_NEAR(j.rotation_std_deg[2], std::sqrt(4.0 / 3.0) * 0.2, 1e-9);
  EXPECT_NEAR(j.rotation_std_deg[0], 0.0, 1e-9);
  EXPECT_FALSE(jackknife_spread(full, {full, full}, 0).valid);
}

TEST(Jackknife, ClaimIsTheLargerWithThePooledRatioAndPerAxisAndDisagreementIsSaid) {
  HandEyeUncertainty cov;
  cov.valid = true;
  cov.position_std_mm = {0.01, 0.02, 0.03};
  cov.rotation_std_deg = {0.01, 0.01, 0.01};
  JackknifeResult jack;
  jack.valid = true;
  jack.position_std_mm = {0.05, 0.02, 0.03};  // ratios 5, 1, 1: pooled sqrt((25 + 1 + 1) / 3) = 3
  jack.rotation_std_deg = {0.005, 0.005, 0.005};
  const ClaimedUncertainty c = claim_of(cov, jack, 2.0);
  EXPECT_NEAR(c.position_ratio, 3.0, 1e-12);
  // The group scaled by its pooled ratio, and x, whose own jackknife is 5x its covariance, claimed
  // at the jackknife's (the pooled 3x would leave it short).
  EXPECT_NEAR(c.position_std_mm[0], 0.05, 1e-12);
  EXPECT_NEAR(c.position_std_mm[2], 0.09, 1e-12);
  EXPECT_EQ(c.rotation_std_deg, cov.rotation_std_deg);  // the jackknife smaller: the covariance
  EXPECT_TRUE(c.jackknife_larger);
  const auto sentence = disagreement_sentence(cov, jack, c);
  ASSERT_TRUE(sentence);
  EXPECT_NE(sentence->find("leaving one pose out moves X by up to 0.050 mm"), std::string::npos) << *sentence;
  EXPECT_NE(sentence->find("3.0x what the covariance predicts"), std::string::npos) << *sentence;
  jack.position_std_mm = {0.015, 0.03, 0.03};
  EXPECT_FALSE(claim_of(cov, jack, 2.0).jackknife_larger);
  EXPECT_NEAR(claim_of(cov, jack, 2.0).position_std_mm[1], 0.02, 1e-12);  // 1.5x: within the jackknife's noise
  // With a lower disagreement ratio the group (pooled 1.35x) is scaled, and x and y (1.5x each)
  // take the jackknife's.
  EXPECT_NEAR(claim_of(cov, jack, 1.2).position_std_mm[0], 0.015, 1e-12);
  EXPECT_NEAR(claim_of(cov, jack, 1.2).position_std_mm[1], 0.03, 1e-12);
  EXPECT_NEAR(claim_of(cov, jack, 1.2).position_std_mm[2], 0.03 * std::sqrt((2.25 + 2.25 + 1.0) / 3.0), 1e-12);
  EXPECT_FALSE(disagreement_sentence(cov, jack, claim_of(cov, jack, 2.0)));
  jack.valid = false;
  EXPECT_EQ(claim_of(cov, jack).position_std_mm, cov.position_std_mm);
}

// Verify of the true X against the capture's poses, the robot stated as in the other tests.
VerifyResult verify_true_x(const Capture& cap) {
  VerifyProblem p;
  p.hand_eye = cap.hand_eye;
  p.sphere_centre_base = cap.sphere_centre_base;
  p.sphere_radius_mm = 12.7;
  p.poses = cap.dataset.poses;
  p.robot = kStated;
  p.tolerance = {1.0, 1.0};
  return verify(p);
}

TEST(RobotNoise, VerifyEstimatesTheNoiseAndJudgesTheClaim) {
  const Capture cap = capture_for(47, {0.05, 0.025});
  const VerifyResult r = verify_true_x(cap);
  ASSERT_TRUE(r.resolved) << r.reason;
  EXPECT_EQ(r.status, VerifyStatus::pass) << r.reason;
  EXPECT_TRUE(r.robot_noise.ran);
  EXPECT_GT(r.robot_noise.used.position_mm, 2.0 * kStated.position_mm);
  EXPECT_TRUE(r.jackknife.valid);
  for (int k = 0; k < 3; ++k) EXPECT_GE(r.claimed.position_std_mm[k], r.uncertainty.position_std_mm[k]);
  // The drift of the true X is within 3x the claim.
  EXPECT_LT(r.drift_translation_mm.norm(), 3.0 * norm3(r.claimed.position_std_mm));
}

TEST(RobotNoise, VerifyModelsPoseErrorsThatFollowThePose) {
  Capture cap = capture_for(47, {0.01, 0.005});
  synthetic::apply_structured_error(cap, kLargeJointOffsets);
  const VerifyResult r = verify_true_x(cap);
  ASSERT_TRUE(r.resolved) << r.reason;
  EXPECT_TRUE(r.pose_structure.structured);
  EXPECT_TRUE(r.structured_error.applied);
  bool said = false;
  for (const auto& w : r.warnings) said = said || w.find("the flange pose corrections follow the pose") == 0;
  EXPECT_TRUE(said);
  EXPECT_EQ(r.uncertainty.position_std_mm, r.structured_error.uncertainty.position_std_mm);
  // The re-solved X is within 3x its claim of the true one, in both groups.
  EXPECT_LT(r.drift_translation_mm.norm(), 3.0 * norm3(r.claimed.position_std_mm));
  EXPECT_LT(r.drift_rotation_deg, 3.0 * norm3(r.claimed.rotation_std_deg));
}

}  // namespace
}  // namespace handeye::calib
