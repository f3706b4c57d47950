#pragma once
// The simulated arm behind the mock controller: a coarse IRB 120 reach check with plausible joint
// angles, pose interpolation during a move, and the repeatability error of a reported pose.
#include "handeye/abb/types.h"

#include <optional>
#include <random>

namespace handeye::mock::arm {

// Joint angles for a flange pose if the wrist centre is within the arm's reach (link lengths of
// the IRB 120), nullopt otherwise. J1..J3 from the arm geometry, J4..J6 from the orientation: good
// enough for a reach check and a JOINTS reply, not a controller's kinematics.
std::optional<abb::JointAngles> irb120_joints(const abb::FlangePose& pose);

// Straight line for the position, slerp for the orientation; t in [0, 1].
abb::FlangePose interpolate(const abb::FlangePose& from, const abb::FlangePose& to, double t);

// The pose with a random position error (sigma_mm per axis) and rotation error (a rotation
// vector with sigma_deg per axis).
abb::FlangePose perturb(const abb::FlangePose& pose, double sigma_mm, double sigma_deg, std::mt19937& rng);

}  // namespace handeye::mock::arm
