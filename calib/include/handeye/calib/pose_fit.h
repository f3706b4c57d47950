#pragma once
// One fit per pose: the arc of the sphere in all the profiles of a pose, merged (the laser plane
// did not move while the robot stood). The one definition of a usable pose: its fit's arc is
// usable (PoseFit::usable) for the bundle, and its fit is ok (PoseFit::centre_usable) for a sphere
// centre (sign search, centres method). The run records it with the pose, the solve and verify
// reuse it.
#include "handeye/calib/sphere_arc.h"

#include <Eigen/Core>

#include <vector>

namespace handeye::calib {

struct DatasetPose;

struct PoseFit {
  double sphere_radius_mm = 0.0;  // the R it was fitted with (a different R needs a new fit)
  ArcFitResult arc;               // inliers index merged_points(pose)

  bool usable() const { return arc.arc_usable(); }
  bool centre_usable() const { return arc.ok(); }
};

// Every profile of the pose, in order, as one point set.
std::vector<Eigen::Vector2d> merged_points(const DatasetPose& pose);

PoseFit fit_pose(const DatasetPose& pose, double sphere_radius_mm, const ArcFitOptions& options = {});

// The arc's inlier points of a fit of this pose (empty unless the fit is usable).
std::vector<Eigen::Vector2d> arc_points(const DatasetPose& pose, const PoseFit& fit);

// The stored fit when it was made with this radius, else a new one.
PoseFit fit_of(const DatasetPose& pose, double sphere_radius_mm, const ArcFitOptions& options = {});

}  // namespace handeye::calib
