// The predicted 1-sigma of a pose set against what the solver claims on a noisy capture of the
// same poses, the greedy pose selection, and the travel order.
#include "handeye/calib/plan_information.h"
#include "handeye/calib/calibration.h"
#include "handeye/calib/pose_fit.h"
#include "synthetic_cell.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace handeye::calib {
namespace {

constexpr RobotRepeatability kRobot{0.01, 0.005};
constexpr std::size_t kProfilesPerPose = 2;

// The information of each pose of a capture's scene, from a noise-free capture of the same poses:
// what a planner knows before the robot moves (the arcs each pose will see, not their noise).
std::vector<PoseInformation> predicted_information(const synthetic::Scene& scene,
                                                   const std::vector<Eigen::Isometry3d>& sensor_poses,
                                                   const Eigen::Isometry3d& hand_eye) {
  synthetic::Scene exact = scene;
  exact.range_noise_mm = 0.0;
  exact.range_noise_per_mm = 0.0;
  const auto cap = synthetic::capture(exact, sensor_poses, hand_eye, {}, kProfilesPerPose, 1);
  InformationModel model;
  model.hand_eye = hand_eye;
  model.sphere_centre_base = cap.sphere_centre_base;
  model.sphere_radius_mm = scene.sphere_radius_mm;
  model.range_noise_mm = scene.range_noise_mm;
  model.robot = kRobot;
  std::vector<PoseInformation> out;
  for (const auto& pose : cap.dataset.poses) {
    const PoseFit fit = fit_pose(pose, scene.sphere_radius_mm);
    out.push_back(pose_information(BundlePose{pose.flange, arc_points(pose, fit)}, model));
  }
  return out;
}

double largest(const std::array<double, 3>& v) {
  return *std::max_element(v.begin(), v.end());
}

TEST(PlanInformation, ThePredictionIsTheCovarianceTheSolverClaimsOnNoisyData) {
  synthetic::Scene scene;
  double ratio_t_sum = 0.0, ratio_r_sum = 0.0;
  double worst_t = 1.0, worst_r = 1.0;
  constexpr int kSeeds = 6;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    synthetic::PosePlan plan;
    plan.seed = static_cast<std::uint32_t>(seed);
    const auto poses = synthetic::plan_sensor_poses(scene, plan);
    const auto hand_eye = synthetic::default_hand_eye();
    const auto predicted = predict_uncertainty(predicted_information(scene, poses, hand_eye));
    ASSERT_TRUE(predicted.determined);
    const auto cap = synthetic::capture(scene, poses, hand_eye, {kRobot.position_mm, kRobot.rotation_deg},
                                        kProfilesPerPose, static_cast<std::uint32_t>(100 + seed));
    CalibrationOptions options;
    options.robot = kRobot;
    // The prediction is the white model's; the quiet structure test models structure in about 7 %
    // of white runs, whose claim is then that model's.
    options.model_pose_structure = false;
    const CalibrationResult solved = calibrate(cap.dataset, options);
    ASSERT_TRUE(solved.ok()) << solved.reason;
    for (int k = 0; k < 3; ++k) {
      const double rt = predicted.uncertainty.position_std_mm[k] / solved.uncertainty.position_std_mm[k];
      const double rr = predicted.uncertainty.rotation_std_deg[k] / solved.uncertainty.rotation_std_deg[k];
      ratio_t_sum += rt;
      ratio_r_sum += rr;
      worst_t = std::abs(std::log(rt)) > std::abs(std::log(worst_t)) ? rt : worst_t;
      worst_r = std::abs(std::log(rr)) > std::abs(std::log(worst_r)) ? rr : worst_r;
    }
  }
  const double mean_t = ratio_t_sum / (3.0 * kSeeds), mean_r = ratio_r_sum / (3.0 * kSeeds);
  std::cout << "predicted / solved 1-sigma: translation mean " << mean_t << " worst " << worst_t << ", rotation mean "
            << mean_r << " worst " << worst_r << "\n";
  EXPECT_NEAR(mean_t, 1.0, 0.1);
  EXPECT_NEAR(mean_r, 1.0, 0.1);
  EXPECT_NEAR(worst_t, 1.0, 0.25);
  EXPECT_NEAR(worst_r, 1.0, 0.25);
}

TEST(PlanInformation, PosesOfOneOrientationLeaveXUndetermined) {
  synthetic::Scene scene;
  synthetic::PosePlan plan;
  plan.count = 8;
  auto poses = synthetic::plan_sensor_poses(scene, plan);
  for (auto& p : poses) p.linear() = poses.front().rotation();
  const auto predicted = predict_uncertainty(predicted_information(scene, poses, synthetic::default_hand_eye()));
  EXPECT_FALSE(predicted.determined);
  EXPECT_FALSE(predicted.uncertainty.valid);
}

TEST(PlanInformation, ChosenPosesBeatTheSameNumberTakenInOrderAndStopAtTheTarget) {
  synthetic::Scene scene;
  synthetic::PosePlan plan;
  plan.count = 60;
  plan.seed = 11;
  const auto candidates = synthetic::plan_sensor_poses(scene, plan);
  const auto info = predicted_information(scene, candidates, synthetic::default_hand_eye());

  PoseSelectionProblem problem;
  problem.candidates = info;
  problem.first = {0};
  problem.max_poses = 10;
  problem.standoff_mm = 300.0;
  const PoseSelection chosen = select_poses(problem);
  ASSERT_EQ(chosen.chosen.size(), 10u);
  EXPECT_EQ(chosen.chosen.front(), 0u);
  EXPECT_FALSE(chosen.target_reached);
  std::vector<std::size_t> sorted = chosen.chosen;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end()) << "a candidate chosen twice";

  const auto& best = chosen.after_each.back();
  ASSERT_TRUE(best.determined);
  const auto in_order = predict_uncertainty(std::vector<PoseInformation>(info.begin(), info.begin() + 10));
  ASSERT_TRUE(in_order.determined);
  auto criterion = [](const UncertaintyPrediction& p) {
    double s = 0.0;
    for (int k = 0; k < 3; ++k)
      s += std::pow(p.uncertainty.position_std_mm[k], 2) +
           std::pow(p.uncertainty.rotation_std_deg[k] * 0.01745 * 300.0, 2);
    return s;
  };
  EXPECT_LT(criterion(best), 0.8 * criterion(in_order));

  // A target between the 6th and the last prediction stops the selection early, once it is met.
  problem.max_poses = 30;
  problem.target =
      Tolerance{largest(best.uncertainty.position_std_mm) * 1.01, largest(best.uncertainty.rotation_std_deg) * 1.01};
  const PoseSelection targeted = select_poses(problem);
  EXPECT_TRUE(targeted.target_reached);
  EXPECT_LE(targeted.chosen.size(), 10u);
  const auto& reached = targeted.after_each.back();
  EXPECT_LE(largest(reached.uncertainty.position_std_mm), problem.target->position_mm);
  EXPECT_LE(largest(reached.uncertainty.rotation_std_deg), problem.target->rotation_deg);
  if (targeted.after_each.size() >= 2) {
    const auto& before = targeted.after_each[targeted.after_each.size() - 2];
    EXPECT_TRUE(largest(before.uncertainty.position_std_mm) > problem.target->position_mm ||
                largest(before.uncertainty.rotation_std_deg) > problem.target->rotation_deg || !before.determined);
  }

  // A target no plan of these candidates reaches: every pose up to the maximum, and said so.
  problem.target = Tolerance{1e-6, 1e-6};
  const PoseSelection unreachable = select_poses(problem);
  EXPECT_FALSE(unreachable.target_reached);
  EXPECT_EQ(unreachable.chosen.size(), 30u);

  problem.first = {60};
  EXPECT_THROW(select_poses(problem), std::invalid_argument);
}

TEST(PlanInformation, TheTravelOrderVisitsEveryPoseOnceAndShortensAShuffledLine) {
  std::vector<Eigen::Isometry3d> line;
  for (int k = 0; k < 12; ++k) {
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.translation() = Eigen::Vector3d(10.0 * k, 0.0, 0.0);
    line.push_back(p);
  }
  std::vector<Eigen::Isometry3d> shuffled = line;
  std::mt19937 rng(4);
  std::shuffle(shuffled.begin() + 1, shuffled.end(), rng);
  auto length = [&](const std::vector<std::size_t>& order) {
    double s = 0.0;
    for (std::size_t k = 1; k < order.size(); ++k) {
      s += (shuffled[order[k]].translation() - shuffled[order[k - 1]].translation()).norm();
    }
    return s;
  };
  const auto order = order_for_travel(shuffled, 0, 100.0, 60.0);
  ASSERT_EQ(order.size(), shuffled.size());
  EXPECT_EQ(order.front(), 0u);
  std::vector<std::size_t> identity(shuffled.size());
  std::iota(identity.begin(), identity.end(), 0);
  std::vector<std::size_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, identity);
  EXPECT_NEAR(length(order), 110.0, 1e-9);  // the line walked end to end from its first pose
  EXPECT_GT(length(identity), length(order));
  EXPECT_THROW(order_for_travel(shuffled, 12, 100.0, 60.0), std::invalid_argument);
}

TEST(PlanInformation, TheTravelOrderUndoesTheZigzagOfTheNearestNeighbour) {
  // From the middle of a line, the nearest neighbour zigzags 0, +1, -2, +3, -4, +5 (25 units);
  // going to one end first and then to the other is 14 or 17.
  std::vector<Eigen::Isometry3d> poses;
  for (double x : {0.0, 1.0, -2.0, 3.0, -4.0, 5.0}) {
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.translation() = Eigen::Vector3d(100.0 * x, 0.0, 0.0);
    poses.push_back(p);
  }
  const auto order = order_for_travel(poses, 0, 100.0, 60.0);
  double seconds = 0.0;
  for (std::size_t k = 1; k < order.size(); ++k)
    seconds += move_seconds(poses[order[k - 1]], poses[order[k]], 100.0, 60.0);
  EXPECT_EQ(order.front(), 0u);
  EXPECT_LE(seconds, 17.0 + 1e-9);
  // A rotation is timed at the reorientation speed: 30 deg at 60 deg/s, against 10 mm at 100 mm/s.
  Eigen::Isometry3d turned = Eigen::Isometry3d::Identity();
  turned.linear() = Eigen::AngleAxisd(30.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  turned.translation() = Eigen::Vector3d(10.0, 0.0, 0.0);
  EXPECT_NEAR(move_seconds(Eigen::Isometry3d::Identity(), turned, 100.0, 60.0), 0.5, 1e-9);
}

}  // namespace
}  // namespace handeye::calib
