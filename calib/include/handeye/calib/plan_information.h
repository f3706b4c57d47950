#pragma once
// What a set of poses will tell about X before the robot moves. The bundle adjustment
// (bundle_solver.h) is linearised at the nominal X and sphere: each pose's expected arc points give
// it a Fisher information on (rotation of X, translation of X, sphere centre), with the pose's own
// flange correction eliminated against its prior (Schur complement). Eliminated, poses add: the
// information of a set is the sum of its poses', and its inverse is the covariance the bundle
// reports for those poses when the data fit the noise model. That makes the 1-sigma of a plan a
// prediction, and choosing poses a greedy optimal design over candidates.
#include "handeye/calib/bundle_solver.h"
#include "handeye/calib/plausibility.h"
#include "handeye/calib/uncertainty.h"

#include <Eigen/Geometry>

#include <cstddef>
#include <optional>
#include <vector>

namespace handeye::calib {

// Order: rotation of X (rad, about the flange axes, X <- exp(phi) X as in HandEyeUncertainty),
// translation of X (mm), sphere centre (mm, base).
using PoseInformation = Eigen::Matrix<double, 9, 9>;

// The model the prediction linearises at: the nominal X and sphere, and the noise the solver will
// find (range noise along the sensor's z, the robot's pose noise per reported pose).
struct InformationModel {
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();
  Eigen::Vector3d sphere_centre_base = Eigen::Vector3d::Zero();
  double sphere_radius_mm = 12.7;
  double range_noise_mm = 0.025;
  RobotRepeatability robot;
};

// One pose: flange as it will be reported, points_mm the arc inliers the sensor will see (x, z in
// the sensor frame, every profile of the pose). Weighted as the bundle weighs them.
PoseInformation pose_information(const BundlePose& pose, const InformationModel& model);

struct UncertaintyPrediction {
  bool determined = false;  // false: the poses leave a combination of X and the sphere free
  HandEyeUncertainty uncertainty;
};

// The predicted covariance of X from the sum of the poses' information.
UncertaintyPrediction predict_uncertainty(const PoseInformation& total);
UncertaintyPrediction predict_uncertainty(const std::vector<PoseInformation>& poses);

// Greedy optimal design: from candidates, add the pose that most lowers the A-criterion, the
// trace of X's covariance with the rotation scaled by the stand-off (mm at the sphere, as in the
// observability analysis), until max_poses are chosen or the predicted 1-sigma meets the target.
struct PoseSelectionProblem {
  std::vector<PoseInformation> candidates;
  std::vector<std::size_t> first;  // candidates taken first, in this order (the reference pose)
  std::size_t max_poses = 15;
  std::size_t min_poses = 5;        // the solver's minimum: never stop below it
  std::optional<Tolerance> target;  // stop when every axis' predicted 1-sigma is within it
  double standoff_mm = 300.0;
};

struct PoseSelection {
  std::vector<std::size_t> chosen;                // candidate indices, in the order chosen
  std::vector<UncertaintyPrediction> after_each;  // the prediction with chosen[0..k]
  bool target_reached = false;
};

// Throws std::invalid_argument for an index of `first` outside the candidates.
PoseSelection select_poses(const PoseSelectionProblem& problem);

// The time of a linear move between two flange poses: the position change at the speed or the
// rotation at the reorientation speed, whichever takes longer (as the robot module plans it).
double move_seconds(const Eigen::Isometry3d& from, const Eigen::Isometry3d& to, double speed_mm_s,
                    double orientation_speed_deg_s);

// A visiting order for short travel: nearest neighbour in move time from `start`, then 2-opt
// (a stretch reversed whenever that makes the open path shorter).
std::vector<std::size_t> order_for_travel(const std::vector<Eigen::Isometry3d>& flanges, std::size_t start,
                                          double speed_mm_s, double orientation_speed_deg_s);

}  // namespace handeye::calib
