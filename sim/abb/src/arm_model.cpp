#include "arm_model.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace handeye::mock::arm {
namespace {

using Quat = std::array<double, 4>;  // w x y z
constexpr double kDeg = M_PI / 180.0;

// IRB 120 geometry (mm): base to J2, J2 to J3, J3 to the wrist centre (302 along, 70 offset),
// wrist centre to the flange.
constexpr double kBaseHeight = 290.0;
constexpr double kUpperArm = 270.0;
const double kForearm = std::hypot(302.0, 70.0);
constexpr double kWristToFlange = 72.0;

Quat multiply(const Quat& a, const Quat& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

Quat normalise(Quat q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& v : q) v /= n;
  return q;
}

}  // namespace

std::optional<abb::JointAngles> irb120_joints(const abb::FlangePose& pose) {
  const auto& q = pose.quaternion;
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  // Rotation matrix columns of the flange frame in the base frame.
  const double r02 = 2 * (x * z + w * y), r12 = 2 * (y * z - w * x), r22 = 1 - 2 * (x * x + y * y);
  const double r20 = 2 * (x * z - w * y), r21 = 2 * (y * z + w * x);
  const auto& p = pose.position_mm;
  const double wx = p[0] - kWristToFlange * r02, wy = p[1] - kWristToFlange * r12,
               wz = p[2] - kWristToFlange * r22;
  const double reach = std::hypot(wx, wy), height = wz - kBaseHeight;
  const double d = std::hypot(reach, height);
  if (d > kUpperArm + kForearm - 1.0 || d < std::abs(kUpperArm - kForearm) + 1.0 || wz < 0.0) return std::nullopt;
  const double cos3 = (d * d - kUpperArm * kUpperArm - kForearm * kForearm) / (2 * kUpperArm * kForearm);
  const double elbow = std::acos(std::clamp(cos3, -1.0, 1.0));
  const double shoulder = std::atan2(reach, height) -
                          std::atan2(kForearm * std::sin(elbow), kUpperArm + kForearm * std::cos(elbow));
  abb::JointAngles j{};
  j[0] = std::atan2(wy, wx) / kDeg;
  j[1] = shoulder / kDeg;
  j[2] = elbow / kDeg - 90.0 + std::atan2(70.0, 302.0) / kDeg;
  j[3] = std::atan2(r12, r02) / kDeg;
  j[4] = std::acos(std::clamp(r22, -1.0, 1.0)) / kDeg;
  j[5] = std::atan2(r21, -r20) / kDeg;
  if (j[0] < -165.0 || j[0] > 165.0) return std::nullopt;
  return j;
}

abb::FlangePose interpolate(const abb::FlangePose& from, const abb::FlangePose& to, double t) {
  t = std::clamp(t, 0.0, 1.0);
  abb::FlangePose out;
  for (int i = 0; i < 3; ++i) out.position_mm[i] = from.position_mm[i] + t * (to.position_mm[i] - from.position_mm[i]);
  Quat a = from.quaternion, b = to.quaternion;
  double dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
  if (dot < 0) {  // the short way round
    for (double& v : b) v = -v;
    dot = -dot;
  }
  if (dot > 0.9995) {
    for (int i = 0; i < 4; ++i) out.quaternion[i] = a[i] + t * (b[i] - a[i]);
  } else {
    const double theta = std::acos(dot);
    const double sa = std::sin((1 - t) * theta) / std::sin(theta), sb = std::sin(t * theta) / std::sin(theta);
    for (int i = 0; i < 4; ++i) out.quaternion[i] = sa * a[i] + sb * b[i];
  }
  out.quaternion = normalise(out.quaternion);
  return out;
}

abb::FlangePose perturb(const abb::FlangePose& pose, double sigma_mm, double sigma_deg, std::mt19937& rng) {
  abb::FlangePose out = pose;
  if (sigma_mm > 0) {
    std::normal_distribution<double> n(0.0, sigma_mm);
    for (double& v : out.position_mm) v += n(rng);
  }
  if (sigma_deg > 0) {
    std::normal_distribution<double> n(0.0, sigma_deg * kDeg);
    const std::array<double, 3> rv{n(rng), n(rng), n(rng)};
    const double angle = std::sqrt(rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2]);
    if (angle > 0) {
      const double s = std::sin(angle / 2) / angle;
      const Quat dq{std::cos(angle / 2), rv[0] * s, rv[1] * s, rv[2] * s};
      out.quaternion = normalise(multiply(dq, pose.quaternion));
    }
  }
  return out;
}

}  // namespace handeye::mock::arm
