// Target checks of the PC side: normalisation, workspace box, speed limit, angles.
#include "handeye/abb/types.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

using namespace handeye::abb;
using testing::HasSubstr;

TEST(Limits, NormalisesNearUnitQuaternionsAndRefusesTheRest) {
  const auto p = normalized(FlangePose{{1, 2, 3}, {1.0004, 0, 0, 0}});
  EXPECT_DOUBLE_EQ(p.quaternion[0], 1.0);
  // A quaternion of norm 2 is a typing mistake, not a rotation to guess at.
  EXPECT_THROW(normalized(FlangePose{{1, 2, 3}, {2, 0, 0, 0}}), handeye::InputError);
  EXPECT_THROW(normalized(FlangePose{{1, 2, 3}, {0, 0, 0, 0}}), handeye::InputError);
  EXPECT_THROW(normalized(FlangePose{{NAN, 2, 3}, {1, 0, 0, 0}}), handeye::InputError);
  EXPECT_THROW(normalized(FlangePose{{1, 2, 3}, {NAN, 0, 0, 0}}), handeye::InputError);
}

TEST(Limits, WorkspaceNamesTheAxisAndTheBounds) {
  const Workspace box{{150, -350, 100}, {600, 350, 700}};
  EXPECT_NO_THROW(check_workspace(box, FlangePose{{150, 350, 700}, {1, 0, 0, 0}}));
  try {
    check_workspace(box, FlangePose{{400, 0, 99.5}, {1, 0, 0, 0}});
    FAIL() << "no LimitError";
  } catch (const LimitError& e) {
    EXPECT_EQ(e.code(), static_cast<int>(ErrorCode::outside_workspace));
    EXPECT_THAT(e.what(), HasSubstr("z = 99.5"));
    EXPECT_THAT(e.what(), HasSubstr("100"));
  }
}

TEST(Limits, SpeedMustBePositiveAndBelowTheLimit) {
  MotionLimits limits;
  limits.max_speed_mm_s = 250;
  EXPECT_NO_THROW(check_speed(limits, 250));
  EXPECT_THROW(check_speed(limits, 250.1), LimitError);
  EXPECT_THROW(check_speed(limits, 0), LimitError);
  EXPECT_THROW(check_speed(limits, -5), LimitError);
  EXPECT_THROW(check_speed(limits, NAN), LimitError);
}

TEST(Limits, RotationAngleTreatsQAndMinusQAlike) {
  const std::array<double, 4> a{1, 0, 0, 0}, b{-1, 0, 0, 0};
  EXPECT_NEAR(rotation_angle_deg(a, b), 0.0, 1e-9);
  const std::array<double, 4> c{std::cos(M_PI / 4), 0, 0, std::sin(M_PI / 4)};  // 90 deg about z
  EXPECT_NEAR(rotation_angle_deg(a, c), 90.0, 1e-9);
  EXPECT_EQ(error_text(4), "outside workspace");
  EXPECT_EQ(error_text(42), "error");
}
