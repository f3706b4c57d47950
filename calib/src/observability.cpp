#include "handeye/calib/observability.h"
#include "handeye/common/angles.h"

#include "handeye/calib/number_text.h"
#include "so3.h"

#include <Eigen/SVD>

#include <cmath>
#include <numbers>
#include <sstream>

namespace handeye::calib {
namespace {

std::string axis_words(const Eigen::Vector3d& v, const char* frame) {
  static const char* const kAxes[3] = {"x", "y", "z"};
  Eigen::Index k = 0;
  v.cwiseAbs().maxCoeff(&k);
  std::string s = std::string(frame) + " " + kAxes[k];
  if (std::abs(v(k)) < 0.9 * v.norm()) {
    s += " (direction " + fixed_text(v.x() / v.norm(), 2) + ", " + fixed_text(v.y() / v.norm(), 2) + ", " +
         fixed_text(v.z() / v.norm(), 2) + ")";
  }
  return s;
}

std::string describe(const Eigen::Matrix<double, 9, 1>& v) {
  const Eigen::Vector3d rot = v.segment<3>(0);
  const Eigen::Vector3d trans = v.segment<3>(3);
  const Eigen::Vector3d centre = v.segment<3>(6);
  const double r = rot.norm(), t = trans.norm(), c = centre.norm();
  std::ostringstream s;
  if (t >= r && c >= 0.3 * t) {
    s << "translation of X along " << axis_words(trans, "flange") << " is confounded with the sphere centre along "
      << axis_words(centre, "base") << ": add tilts about a second axis (rotations that do not share this axis)";
  } else if (t >= r) {
    s << "translation of X along " << axis_words(trans, "flange")
      << ": vary the orientations more (larger tilts, more yaw)";
  } else if (t >= 0.3 * r) {
    s << "rotation of X about " << axis_words(rot, "flange") << " trades against its translation along "
      << axis_words(trans, "flange")
      << ": place the arc at different x across the field of view and vary the cut offset";
  } else {
    s << "rotation of X about " << axis_words(rot, "flange")
      << ": vary the cut offset and the arc position across the field of view, and add yaw";
  }
  return s.str();
}

}  // namespace

const char* to_string(ObservabilityLevel level) {
  switch (level) {
    case ObservabilityLevel::good:
      return "good";
    case ObservabilityLevel::weak:
      return "weak";
    case ObservabilityLevel::degenerate:
      return "degenerate";
  }
  return "unknown";
}

ObservabilityResult analyse_observability(const ObservabilityProblem& problem) {
  ObservabilityResult out;
  const std::size_t n = problem.flanges.size();
  Eigen::MatrixXd j(3 * static_cast<Eigen::Index>(n), 9);
  const Eigen::Matrix3d rx = problem.hand_eye.rotation();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Matrix3d rb = problem.flanges[i].rotation();
    const Eigen::Vector3d lever = rx * problem.centres_sensor[i];
    const Eigen::Index row = 3 * static_cast<Eigen::Index>(i);
    // X <- exp(phi) X: d/dphi = -R_i [R_X p_i]x; phi = displacement at the stand-off / stand-off.
    j.block<3, 3>(row, 0) = -rb * so3::skew(lever) / problem.standoff_mm;
    j.block<3, 3>(row, 3) = rb;
    j.block<3, 3>(row, 6) = -Eigen::Matrix3d::Identity();
  }
  if (n < 3) {
    out.condition_number = std::numeric_limits<double>::infinity();
    out.level = ObservabilityLevel::degenerate;
    out.weakest_direction = "fewer than 3 poses cannot fix the 9 unknowns of X and the sphere centre";
    return out;
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(j, Eigen::ComputeFullV);
  out.singular_values = svd.singularValues();
  const double smax = out.singular_values(0);
  const double smin = out.singular_values(8);
  out.condition_number = smin > smax * 1e-15 ? smax / smin : std::numeric_limits<double>::infinity();
  out.weakest_vector = svd.matrixV().col(8);
  out.weakest_direction = describe(out.weakest_vector);
  if (!(out.condition_number <= problem.degenerate_condition)) {
    out.level = ObservabilityLevel::degenerate;
  } else if (out.condition_number > problem.weak_condition) {
    out.level = ObservabilityLevel::weak;
  }
  return out;
}

RotationSpread rotation_spread(const std::vector<Eigen::Isometry3d>& flanges) {
  RotationSpread out;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (std::size_t a = 0; a < flanges.size(); ++a) {
    for (std::size_t b = a + 1; b < flanges.size(); ++b) {
      const Eigen::Vector3d w = so3::log(flanges[b].rotation() * flanges[a].rotation().transpose());
      scatter += w * w.transpose();
      out.max_angle_deg = std::max(out.max_angle_deg, w.norm() * kDegPerRad);
    }
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  const Eigen::Vector3d& ev = eig.eigenvalues();  // ascending
  out.second_axis_ratio = ev(2) > 0 ? std::sqrt(std::max(ev(1), 0.0) / ev(2)) : 0.0;
  out.second_axis_spread_deg =
      flanges.empty() ? 0.0 : std::sqrt(std::max(ev(1), 0.0) / static_cast<double>(flanges.size())) * kDegPerRad;
  out.main_axis = eig.eigenvectors().col(2);
  return out;
}

std::optional<std::string> check_rotation_diversity(const std::vector<Eigen::Isometry3d>& flanges,
                                                    double min_angle_deg) {
  const RotationSpread spread = rotation_spread(flanges);
  if (spread.max_angle_deg < min_angle_deg) {
    return "the poses do not rotate (largest relative rotation " + fixed_text(spread.max_angle_deg, 2) +
           " deg): pure translations fix the rotation of X but not its translation; add tilts about two axes";
  }
  if (spread.second_axis_ratio < 0.035 || spread.second_axis_spread_deg < 0.5 * min_angle_deg) {
    const Eigen::Vector3d axis = spread.main_axis;
    const Eigen::Vector3d axis_flange = flanges.front().rotation().transpose() * axis;
    return "all rotations share one axis (base direction " + fixed_text(axis.x(), 2) + ", " + fixed_text(axis.y(), 2) +
           ", " + fixed_text(axis.z(), 2) + "; " + axis_words(axis_flange, "flange") +
           "): the translation of X along that axis is confounded with the sphere centre; add tilts about a second "
           "axis";
  }
  return std::nullopt;
}

}  // namespace handeye::calib
