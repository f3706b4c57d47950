#pragma once
// Verify an accepted X with new poses around the sphere: how far the new points lie from the
// stored sphere seen through the stored X, and X and the sphere centre re-solved from the new
// poses (bundle seeded at the stored X, so a mirror solution of a few poses cannot be picked):
// the drift of X and the shift of the sphere centre, judged against a tolerance.
#include "handeye/calib/bundle_solver.h"
#include "handeye/calib/dataset.h"
#include "handeye/calib/jackknife.h"
#include "handeye/calib/plausibility.h"
#include "handeye/calib/uncertainty.h"

#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace handeye::calib {

struct VerifyProblem {
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();    // the accepted X
  Eigen::Vector3d sphere_centre_base = Eigen::Vector3d::Zero();  // from the same calibration
  double sphere_radius_mm = 12.7;
  std::vector<DatasetPose> poses;                  // the new poses; a recorded fit (fit_pose) is reused
  RobotRepeatability robot;                        // stated: the floor of the pose noise estimated from the new poses
  RobotRepeatability robot_noise_limit{0.3, 0.1};  // as CalibrationOptions::robot_noise_limit
  bool jackknife = true;                           // the claim is the larger of covariance and jackknife per axis
  Tolerance tolerance;                             // on the drift of X (|dt| and the rotation angle)
  // The accepted X's own claimed 1-sigma (largest per axis); 0 when the stored result has none.
  // The drift is the difference of two estimates, so its noise is both of theirs.
  double stored_position_std_mm = 0.0;
  double stored_rotation_std_deg = 0.0;
  double plausibility_ratio = 5.0;
  ArcFitOptions arc;
};

enum class VerifyStatus {
  pass,          // X drifted less than the tolerance
  fail,          // X drifted more than the tolerance, by more than the drift's noise explains
  inconclusive,  // the new poses do not determine X to within the tolerance, or the drift
                 // exceeds the tolerance by less than its noise
  implausible,   // the new data do not fit the noise model (see plausibility)
  unsolvable,    // too few usable poses, or the re-solve failed
};

struct VerifyResult {
  VerifyStatus status = VerifyStatus::unsolvable;
  std::string reason;  // why not pass
  std::vector<std::string> warnings;
  // The stored model (X, c, R) against the new points.
  std::size_t points = 0;
  double stored_residual_rms_mm = 0.0;
  double stored_residual_max_mm = 0.0;
  std::vector<std::optional<double>> stored_pose_rms_mm;  // per pose; empty for unusable poses
  std::vector<PoseFit> fits;                              // per pose
  // Re-solved from the new poses.
  bool resolved = false;
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();
  Eigen::Vector3d sphere_centre_base = Eigen::Vector3d::Zero();
  HandEyeUncertainty uncertainty;  // the covariance's (the structured model's when applied)
  JackknifeResult jackknife;
  ClaimedUncertainty claimed;  // what `inconclusive` is judged on
  RobotNoiseEstimate robot_noise;
  PoseStructureResult pose_structure;    // do the corrections follow the pose
  StructuredPoseError structured_error;  // applied: the re-solved X and its covariance are that model's
  Eigen::Vector3d drift_translation_mm = Eigen::Vector3d::Zero();  // new - stored, flange frame
  double drift_rotation_deg = 0.0;
  double sphere_shift_mm = 0.0;  // |new c - stored c|
  // 1-sigma of the drift (new and stored claims combined, largest per axis): a fail needs the
  // drift beyond the tolerance by more than kVerifyFailSigmas of it.
  double drift_std_mm = 0.0;
  double drift_std_deg = 0.0;
  PlausibilityCheck plausibility;

  bool passed() const { return status == VerifyStatus::pass; }
};

// How far beyond the tolerance (in the drift's 1-sigma) a drift must be to fail. Measured on 200
// unchanged synthetic cells, 10 poses, tolerance 0.1 mm / 0.1 deg: a plain drift > tolerance
// test said "recalibrate" 51 times (26 %), this rule never (119 pass, 81 inconclusive).
inline constexpr double kVerifyFailSigmas = 2.0;

VerifyResult verify(const VerifyProblem& problem);

const char* to_string(VerifyStatus status);

}  // namespace handeye::calib
