#pragma once
// What the RAPID module computes in `num` (a 32-bit float), computed the same way for the mock
// controller: the numbers of a TARGET, its norm check and normalisation, the workspace box, the
// planned move time and the in-position test of scripts/rapid/HandEyeServer.mod.
#include "handeye/abb/types.h"

namespace handeye::mock::rapid {

// The module's tolerances for "in position" (ARRIVE_MM, ARRIVE_Q).
inline constexpr float kArriveMm = 0.05f;
inline constexpr float kArriveQ = 0.0004f;  // per quaternion component: about 0.05 deg about one axis

// A value as a RAPID num holds it.
inline float num(double value) {
  return static_cast<float>(value);
}
// Every component of the pose rounded to num.
abb::FlangePose as_num(const abb::FlangePose& pose);

// Sqrt(q1*q1 + ... + q4*q4) in num arithmetic.
float quaternion_norm(const abb::FlangePose& pose);
// NOrient: the quaternion divided by its norm, in num arithmetic.
abb::FlangePose normalised(const abb::FlangePose& pose);
// InBox: every coordinate within [min, max], compared in num.
bool in_box(const abb::Workspace& box, const abb::FlangePose& pose);

// The module's in-position test: the position within kArriveMm (Distance, in num) and every
// quaternion component within kArriveQ of the target's, q and -q being the same rotation. No
// angle from a dot product: near 1 a num dot product is quantised (1, 1 - 2^-24, 1 - 2^-23, ...),
// so 2 ACos(dot) of two equal quaternions can come out as 0.056 deg.
bool in_position(const abb::FlangePose& current, const abb::FlangePose& target);

// The module's planned move time, in num: Max(Distance / v, AngleDeg / VORI) with AngleDeg from
// the dot product (its quantisation is harmless here, a few hundredths of a degree).
float planned_seconds(const abb::FlangePose& from, const abb::FlangePose& to, float speed_mm_s,
                      float orientation_speed_deg_s);

}  // namespace handeye::mock::rapid
