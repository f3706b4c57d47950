#pragma once
// The reference method (Wang and Dai 2015): B_i X p_i = c for every pose, p_i the sphere centre in
// the sensor frame from one circle fit, c the unknown fixed sphere centre in base. Linear seed over
// (vec R_X, t_X, c), projection onto SO(3), sign search over p_i.y, nonlinear refinement.
#include "handeye/calib/uncertainty.h"

#include <Eigen/Geometry>

#include <string>
#include <vector>

namespace handeye::calib {

struct CentreObservation {
  Eigen::Isometry3d flange = Eigen::Isometry3d::Identity();  // B_i as reported
  Eigen::Vector2d circle_centre{0, 0};                       // (x, z) of the sphere centre in the sensor frame
  double offset_mm = 0.0;                                    // |y| of the sphere centre, d
  // r of the fitted circle when p_i came from one (then d = sqrt(R^2 - r^2) follows a fitted R);
  // 0 when the centre was given directly.
  double circle_radius_mm = 0.0;
  int y_sign = 0;  // +1 or -1 when known, 0 when it has to be searched
};

struct CentresProblem {
  std::vector<CentreObservation> observations;
  double sphere_radius_mm = 12.7;
  bool fit_radius = false;
  // Sign search: branch and bound over the unknown signs, every node a rigid fit (below).
  std::size_t keep_candidates = 4;  // the lowest-cost assignments kept (and provably the lowest)
  std::size_t node_budget = 1000;   // rigid fits before the search gives up proving (exhaustive false)
};

// One sign assignment with X and c refined for it: the rigid least-squares fit of
// sum |B_i (R_X p_i + t_X) - c|^2 with R_X on SO(3) (Gauss-Newton, not the projected linear seed).
struct SignCandidate {
  std::vector<int> signs;  // +1 / -1 per observation
  double cost_mm2 = 0.0;   // refined rigid cost, sum of squared centre residuals
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();
  Eigen::Vector3d sphere_centre_base = Eigen::Vector3d::Zero();
};

struct SignSearchResult {
  bool ok = false;
  std::string reason;
  std::vector<int> signs;            // of candidates[0]
  std::vector<int> next_best_signs;  // of candidates[1], empty if none
  // Refined rigid costs (mm^2) of the best and the next-best assignment: the same measure for
  // every assignment.
  double best_cost_mm2 = 0.0;
  double next_best_cost_mm2 = 0.0;  // infinity when every sign was known
  // The lowest-cost assignments, best first (at most keep_candidates).
  std::vector<SignCandidate> candidates;
  // The search finished: no assignment outside `candidates` costs less than the last of them.
  // (Pruning drops a branch only when the rigid cost of its first k poses, a lower bound of the
  // cost of every completion, is not below the keep_candidates-th best complete cost.)
  bool exhaustive = false;
  std::size_t assignments_evaluated = 0;  // rigid fits (branch-and-bound nodes)
};

SignSearchResult search_signs(const CentresProblem& problem);

struct CentresResult {
  bool ok = false;
  std::string reason;
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();  // X, flange <- sensor
  Eigen::Vector3d sphere_centre_base = Eigen::Vector3d::Zero();
  double sphere_radius_mm = 0.0;
  double sphere_radius_std_mm = 0.0;
  SignSearchResult signs;
  std::vector<Eigen::Vector3d> centres_sensor;  // p_i with the chosen signs (and fitted R)
  std::vector<Eigen::Vector3d> centres_base;    // B_i X p_i
  HandEyeUncertainty uncertainty;
  Eigen::Matrix3d sphere_centre_covariance = Eigen::Matrix3d::Zero();
  double variance_factor = 0.0;  // residual variance, mm^2 per component
  bool converged = false;
};

// Searches the signs that are not known, then refines. Needs at least 5 observations.
CentresResult solve_from_centres(const CentresProblem& problem);

// X, c from given signs: linear least squares, projection onto SO(3), re-solve of t_X and c.
struct LinearHandEye {
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();
  Eigen::Vector3d sphere_centre_base = Eigen::Vector3d::Zero();
  double cost_mm2 = 0.0;
};
LinearHandEye linear_hand_eye(const std::vector<Eigen::Isometry3d>& flanges,
                              const std::vector<Eigen::Vector3d>& centres_sensor);

// X, c from given signs by the rigid fit the sign search ranks with, from each start rotation
// of X (the lowest cost wins); with no start, from the linear seed and the 24 rotations of a cube.
LinearHandEye rigid_hand_eye(const std::vector<Eigen::Isometry3d>& flanges,
                             const std::vector<Eigen::Vector3d>& centres_sensor,
                             const std::vector<Eigen::Matrix3d>& starts = {});

}  // namespace handeye::calib
