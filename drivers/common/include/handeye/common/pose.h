#pragma once
// The one pose type: a rigid transform as a position in mm and a quaternion in ABB's order
// [q1 q2 q3 q4] = [w x y z]. What it is the pose of (tool0 in the base frame, the sensor on the
// flange) is said by the name of the field or alias that holds it. The unit-quaternion check that
// every reader of a pose uses is here too.
#include "handeye/common/errors.h"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <string>

namespace handeye {

struct Pose {
  std::array<double, 3> position_mm{0.0, 0.0, 0.0};
  std::array<double, 4> quaternion{1.0, 0.0, 0.0, 0.0};
  bool operator==(const Pose&) const = default;
};

// How far from 1 a quaternion's norm may be and still count as a unit quaternion: a quaternion
// written with 4-6 decimals is within a few 1e-5; anything further off is a mistake, not rounding.
inline constexpr double kUnitQuaternionTolerance = 1e-3;

inline double quaternion_norm(const std::array<double, 4>& q) {
  return std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
}

// Empty when q is a unit quaternion within `tolerance`; otherwise what is wrong with it.
inline std::string unit_quaternion_problem(const std::array<double, 4>& q,
                                           double tolerance = kUnitQuaternionTolerance) {
  const double norm = quaternion_norm(q);
  if (!std::isfinite(norm)) return "expected a unit quaternion, it has a component that is not a finite number";
  if (std::abs(norm - 1.0) > tolerance) {
    return fmt::format("expected a unit quaternion, norm is {:.6g} (differs from 1 by more than {:g})", norm,
                       tolerance);
  }
  return {};
}

// The pose with its quaternion scaled to exactly unit length. Throws InputError naming `what`
// unless every number is finite and the quaternion is a unit quaternion within `tolerance`.
inline Pose normalized(const Pose& pose, const std::string& what = "pose",
                       double tolerance = kUnitQuaternionTolerance) {
  for (double v : pose.position_mm) {
    if (!std::isfinite(v)) throw InputError(what + ": a position component is not a finite number");
  }
  if (const auto problem = unit_quaternion_problem(pose.quaternion, tolerance); !problem.empty()) {
    throw InputError(what + ": " + problem);
  }
  Pose out = pose;
  const double norm = quaternion_norm(pose.quaternion);
  for (double& v : out.quaternion) v /= norm;
  return out;
}

}  // namespace handeye
