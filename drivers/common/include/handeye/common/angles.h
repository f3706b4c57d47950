#pragma once
// Degrees and radians: one conversion for every layer. Interfaces speak degrees (RAPID, the
// configuration, reports); Eigen speaks radians.
#include <numbers>

namespace handeye {

inline constexpr double kDegPerRad = 180.0 / std::numbers::pi;
inline constexpr double kRadPerDeg = std::numbers::pi / 180.0;

constexpr double degrees(double radians) {
  return radians * kDegPerRad;
}
constexpr double radians(double degrees) {
  return degrees * kRadPerDeg;
}

}  // namespace handeye
