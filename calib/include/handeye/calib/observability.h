#pragma once
// Is X determined by these poses? The Jacobian of B_i X p_i - c with respect to (rotation of X,
// translation of X, c), rotation expressed as the displacement it causes at the stand-off, so
// that all columns are in mm. Its condition number and weakest direction, in words.
#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace handeye::calib {

struct ObservabilityProblem {
  std::vector<Eigen::Isometry3d> flanges;       // B_i
  std::vector<Eigen::Vector3d> centres_sensor;  // p_i
  Eigen::Isometry3d hand_eye = Eigen::Isometry3d::Identity();
  double standoff_mm = 300.0;
  double weak_condition = 80.0;         // above: warning
  double degenerate_condition = 1.0e4;  // above: refused
};

enum class ObservabilityLevel { good, weak, degenerate };

struct ObservabilityResult {
  double condition_number = 0.0;
  Eigen::Matrix<double, 9, 1> singular_values = Eigen::Matrix<double, 9, 1>::Zero();
  // Right singular vector of the smallest singular value: (rotation * standoff, t_X, c).
  Eigen::Matrix<double, 9, 1> weakest_vector = Eigen::Matrix<double, 9, 1>::Zero();
  std::string weakest_direction;  // in words, with what to do about it
  ObservabilityLevel level = ObservabilityLevel::good;
};

ObservabilityResult analyse_observability(const ObservabilityProblem& problem);

// How the orientations of a pose set spread: the pairwise relative rotation vectors.
struct RotationSpread {
  double max_angle_deg = 0.0;           // the largest relative rotation between two poses
  double second_axis_ratio = 0.0;       // sqrt of the 2nd / 1st principal value: 0 when all share one axis
  double second_axis_spread_deg = 0.0;  // rms rotation about the second principal axis, per pose
  Eigen::Vector3d main_axis = Eigen::Vector3d::UnitZ();  // base frame
};
RotationSpread rotation_spread(const std::vector<Eigen::Isometry3d>& flanges);

// Before any solve: refuses pose sets whose rotations cannot fix X at all (pure translations,
// or every rotation about one axis). Returns the reason, or nullopt when the set is usable.
std::optional<std::string> check_rotation_diversity(const std::vector<Eigen::Isometry3d>& flanges,
                                                    double min_angle_deg = 2.0);

const char* to_string(ObservabilityLevel level);

}  // namespace handeye::calib
