#include "handeye/calib/pose_fit.h"

#include "handeye/calib/dataset.h"

namespace handeye::calib {

std::vector<Eigen::Vector2d> merged_points(const DatasetPose& pose) {
  std::vector<Eigen::Vector2d> points;
  for (const auto& profile : pose.profiles) points.insert(points.end(), profile.begin(), profile.end());
  return points;
}

PoseFit fit_pose(const DatasetPose& pose, double sphere_radius_mm, const ArcFitOptions& options) {
  PoseFit fit;
  fit.sphere_radius_mm = sphere_radius_mm;
  fit.arc = fit_sphere_arc(ArcFitProblem{merged_points(pose), sphere_radius_mm, options});
  return fit;
}

std::vector<Eigen::Vector2d> arc_points(const DatasetPose& pose, const PoseFit& fit) {
  if (!fit.usable()) return {};
  return corrected_inliers(merged_points(pose), fit.arc, fit.sphere_radius_mm);
}

PoseFit fit_of(const DatasetPose& pose, double sphere_radius_mm, const ArcFitOptions& options) {
  if (pose.fit && pose.fit->sphere_radius_mm == sphere_radius_mm) return *pose.fit;
  return fit_pose(pose, sphere_radius_mm, options);
}

}  // namespace handeye::calib
