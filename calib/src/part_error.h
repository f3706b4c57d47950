#pragma once
// The error of a measured point, from X's covariance, the robot's estimated pose error and the
// sensor's range noise: at the sphere (part_error_of, with its held-out check) and at the
// configuration's work points (work_point_bounds). Both build the point's error from the same
// pieces below.
#include "handeye/calib/bundle_solver.h"
#include "handeye/calib/calibration.h"

#include <Eigen/Core>

#include <vector>

namespace handeye::calib {

// d(X q) / d(rotation of X, translation of X), X <- exp(phi) X: a point of the sensor frame in
// the flange frame moves by phi x (R_X q) + dt (the rotation turns it about the flange origin
// through X's translation, so its lever is R_X q).
Eigen::Matrix<double, 3, 6> flange_point_jacobian(const Eigen::Isometry3d& hand_eye, const Eigen::Vector3d& q);

// The robot pose noise a point's error takes: per component the larger of the noise used and
// the noise estimated from the run.
RobotRepeatability point_robot_noise(const RobotNoiseEstimate& noise);

// Covariance (mm^2) of the error an isotropic robot pose error puts on a point at `arm` from the
// flange origin (any frame: isotropic noise looks the same in each).
Eigen::Matrix3d robot_point_covariance(const Eigen::Vector3d& arm, const RobotRepeatability& robot);

// Covariance (mm^2) of the range noise along the view direction `view` (a unit vector).
Eigen::Matrix3d range_point_covariance(const Eigen::Vector3d& view, double range_noise_mm);

// A covariance that is at least each of a and b in every direction: in the basis where both are
// diagonal (a's generalised eigenvectors), the larger of the two per axis. a + b when a is not
// positive definite.
Eigen::Matrix3d larger_covariance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

// The radius of the ball about 0 that holds `probability` of a zero-mean Gaussian with this
// covariance (the quantile of |e|): between 1.96 and 2.80 x the largest sigma at 0.95.
double gaussian_ball_radius(const Eigen::Matrix3d& covariance, double probability = 0.95);

PartErrorBound part_error_of(const BundleProblem& bp, const BundleResult& solve, const CalibrationResult& r);

// One bound per work point from a solved result (empty when its covariance is not valid or it is
// not the bundle's).
std::vector<WorkPointBound> work_point_bounds(const std::vector<WorkPoint>& points, const CalibrationResult& r);

}  // namespace handeye::calib
