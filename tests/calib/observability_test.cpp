// Observability: condition number and the weakest direction in words.
#include "handeye/calib/observability.h"
#include "synthetic_cell.h"

#include <gtest/gtest.h>

namespace handeye::calib {
namespace {

ObservabilityProblem problem_for(const synthetic::PosePlan& plan) {
  synthetic::Scene scene;
  ObservabilityProblem p;
  p.hand_eye = synthetic::default_hand_eye();
  for (const auto& s : synthetic::plan_sensor_poses(scene, plan)) {
    p.flanges.push_back(s * p.hand_eye.inverse());
    p.centres_sensor.push_back(s.inverse() * scene.sphere_centre_base);
  }
  return p;
}

TEST(Observability, WellSpreadPosesAreGood) {
  const auto r = analyse_observability(problem_for({}));
  EXPECT_EQ(r.level, ObservabilityLevel::good);
  EXPECT_GT(r.condition_number, 1.0);
  EXPECT_LT(r.condition_number, 80.0);
  EXPECT_FALSE(r.weakest_direction.empty());
}

TEST(Observability, SmallTiltsAreWeakAndNamed) {
  synthetic::PosePlan plan;
  plan.tilt_min_deg = 0.8;
  plan.tilt_max_deg = 1.2;
  plan.yaw_span_deg = 20.0;
  const auto r = analyse_observability(problem_for(plan));
  EXPECT_NE(r.level, ObservabilityLevel::good) << r.condition_number;
  EXPECT_NE(r.weakest_direction.find("translation of X along flange"), std::string::npos) << r.weakest_direction;
}

TEST(Observability, RotationsAboutOneAxisAreDegenerate) {
  ObservabilityProblem p = problem_for({});
  const Eigen::Matrix3d r0 = p.flanges[0].rotation();
  for (std::size_t i = 0; i < p.flanges.size(); ++i) {
    p.flanges[i].linear() =
        Eigen::AngleAxisd(0.2 * static_cast<double>(i), Eigen::Vector3d::UnitZ()).toRotationMatrix() * r0;
  }
  const auto r = analyse_observability(p);
  EXPECT_EQ(r.level, ObservabilityLevel::degenerate);
  EXPECT_NE(r.weakest_direction.find("confounded with the sphere centre"), std::string::npos) << r.weakest_direction;
  const auto why = check_rotation_diversity(p.flanges);
  ASSERT_TRUE(why);
  EXPECT_NE(why->find("share one axis"), std::string::npos);
}

TEST(Observability, PureTranslationsAreRefusedBeforeSolving) {
  std::vector<Eigen::Isometry3d> poses(6, Eigen::Isometry3d::Identity());
  for (std::size_t i = 0; i < poses.size(); ++i)
    poses[i].translation() = Eigen::Vector3d(10.0 * static_cast<double>(i), 0, 0);
  const auto why = check_rotation_diversity(poses);
  ASSERT_TRUE(why);
  EXPECT_NE(why->find("do not rotate"), std::string::npos);
  EXPECT_FALSE(check_rotation_diversity(problem_for({}).flanges));
}

}  // namespace
}  // namespace handeye::calib
