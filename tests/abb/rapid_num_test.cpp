// The mock's float32 model of the module's arithmetic (handeye/mock/rapid_num.h): the in-position
// test must accept every exactly reached target, which an angle from a float32 dot product does not.
#include "handeye/mock/rapid_num.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rapid = handeye::mock::rapid;
using handeye::abb::FlangePose;

namespace {

// Random unit quaternions (uniform on the sphere), positions inside the IRB 120's reach.
std::vector<FlangePose> random_poses(int n) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> p(-500.0, 500.0);
  std::vector<FlangePose> out;
  for (int i = 0; i < n; ++i) {
    FlangePose pose{{p(rng), p(rng), p(rng)}, {g(rng), g(rng), g(rng), g(rng)}};
    out.push_back(rapid::normalised(pose));  // what NOrient leaves in the robtarget
  }
  return out;
}

// The former test: 2 ACos(|dot|) < 0.05 deg, in float32 as the module computed it.
bool angle_test_in_float(const FlangePose& a, const FlangePose& b) {
  float d = 0.0f;
  for (int i = 0; i < 4; ++i) d += rapid::num(a.quaternion[i]) * rapid::num(b.quaternion[i]);
  d = std::min(1.0f, std::abs(d));
  return 2.0f * std::acos(d) * 180.0f / static_cast<float>(M_PI) < 0.05f;
}

FlangePose rotated_about_x(const FlangePose& pose, double deg) {
  const double h = deg * M_PI / 360.0;
  const double c = std::cos(h), s = std::sin(h);
  const auto& q = pose.quaternion;  // dq * q with dq = [c, s, 0, 0]
  FlangePose out = pose;
  out.quaternion = {c * q[0] - s * q[1], c * q[1] + s * q[0], c * q[2] - s * q[3], c * q[3] + s * q[2]};
  return out;
}

}  // namespace

TEST(RapidNum, EveryExactlyReachedTargetIsInPosition) {
  const auto poses = random_poses(20000);
  int angle_misses = 0;
  for (const auto& target : poses) {
    const FlangePose reached = rapid::as_num(target);  // CRobT returns the target's nums
    ASSERT_TRUE(rapid::in_position(reached, target));
    FlangePose flipped = reached;  // q and -q: the same rotation
    for (double& v : flipped.quaternion) v = -v;
    ASSERT_TRUE(rapid::in_position(flipped, target));
    angle_misses += !angle_test_in_float(reached, target);
  }
  // Why the module compares components: the angle test misses some of these very targets.
  EXPECT_GT(angle_misses, 0);
}

TEST(RapidNum, TargetsNotReachedAreNotInPosition) {
  for (const auto& target : random_poses(2000)) {
    EXPECT_FALSE(rapid::in_position(rotated_about_x(target, 0.2), target));
    FlangePose off = target;
    off.position_mm[2] += 0.06;
    EXPECT_FALSE(rapid::in_position(off, target));
    FlangePose near = target;
    near.position_mm[0] += 0.03;
    EXPECT_TRUE(rapid::in_position(rotated_about_x(near, 0.01), target));
  }
}

TEST(RapidNum, NumbersAreFloat32AsInTheModule) {
  // 600.00001 is 600 in a num: inside a box that ends at 600, as the module sees it.
  const FlangePose edge{{600.00001, 0.0, 400.0}, {1.0, 0.0, 0.0, 0.0}};
  EXPECT_TRUE(rapid::in_box(handeye::abb::Workspace{}, edge));
  EXPECT_FALSE(rapid::in_box(handeye::abb::Workspace{}, FlangePose{{600.0001, 0.0, 400.0}, {1, 0, 0, 0}}));
  EXPECT_EQ(rapid::as_num(edge).position_mm[0], 600.0);
  // 10 mm at 100 mm/s against 6 deg at 60 deg/s: 0.1 s either way.
  const FlangePose from{{400.0, 0.0, 400.0}, {1.0, 0.0, 0.0, 0.0}};
  FlangePose to = rotated_about_x(from, 6.0);
  to.position_mm[0] += 10.0;
  EXPECT_NEAR(rapid::planned_seconds(from, to, 100.0f, 60.0f), 0.1f, 1e-4f);
}
