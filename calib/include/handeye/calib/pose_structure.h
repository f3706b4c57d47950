#pragma once
// A model-adequacy test of the bundle's per-pose corrections: do they follow the pose? The
// covariance and the jackknife both take the robot's pose errors as independent from pose to
// pose. A smooth error (joint offsets, sag under the sensor's load) is a function of the pose:
// it biases every leave-one-out solve alike, so the jackknife cannot see it, and the part of it
// that X absorbs is larger than white noise of the same size would leave. What the corrections
// do show is the structure itself: regressed on the flange's tilt (its z axis) and position, white
// corrections are explained no better than chance, structured ones are. Where they are, the bundle
// solves X with the structure in the model (StructuredPoseError, bundle_solver.h).
#include <Eigen/Geometry>

#include <string>
#include <vector>

namespace handeye::calib {

struct PoseStructureProblem {
  std::vector<Eigen::Isometry3d> flanges;                // as reported
  std::vector<Eigen::Matrix<double, 6, 1>> corrections;  // rotation vector (rad), translation (mm)
  double structured_f = 4.0;  // F above this (either group): the corrections follow the pose, said in words
  // Below this chance of an F as large from independent corrections (either group, each at half
  // of it), the bundle models the structure: a quieter test than the one said in words, because
  // modelling structure that is not there costs little (in white runs the claim rises by 1-2 % on
  // average, the accuracy does not change) and missing structure that is there under-claims by up
  // to 1.7x. White corrections passed it in 3 of 64 test runs and in 7-8 of 100 Monte Carlo trials
  // per case (the nominal chance is conservative: the corrections are shrunk by their priors).
  double model_level = 0.1;
};

struct PoseStructureResult {
  bool tested = false;  // false: too few poses to regress on (fewer than 10)
  // F statistic of the regression on [1, tilt x, tilt y, position x, y, z], pooled over the three
  // axes of a group: explained variance per regressor over residual variance per degree of freedom.
  // About 1 for white pose errors (at most 2.1 in the synthetic runs), up to 90 for joint offsets and sag.
  double rotation_f = 0.0;
  double position_f = 0.0;
  double rotation_explained = 0.0;  // R^2: fraction of the corrections' variance the pose explains
  double position_explained = 0.0;
  double rotation_p = 1.0;  // chance of an F as large from independent corrections
  double position_p = 1.0;
  bool structured = false;   // F above structured_f: said in words
  bool significant = false;  // p below model_level (or structured): the bundle models it
};

PoseStructureResult test_pose_structure(const PoseStructureProblem& problem);

// The regressors, one row per flange: 1, its tilt (z axis x, y), its position about the mean in
// units of 100 mm (so that the columns are of similar size; tilts are cosines).
Eigen::MatrixXd pose_features(const std::vector<Eigen::Isometry3d>& flanges);

// In words, when the corrections follow the pose, and whether X was solved with the structure
// modelled (the bundle's StructuredPoseError applied).
std::string pose_structure_sentence(const PoseStructureResult& structure, bool modelled);

}  // namespace handeye::calib
