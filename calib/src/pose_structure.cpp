#include "handeye/calib/pose_structure.h"

#include "handeye/calib/number_text.h"

#include <Eigen/Dense>
#include <boost/math/distributions/fisher_f.hpp>

#include <algorithm>

namespace handeye::calib {
namespace {

constexpr int kRegressors = 6;  // 1, tilt x, tilt y, position x, y, z
constexpr std::size_t kMinStructurePoses = 10;

struct GroupFit {
  double f = 0.0;
  double explained = 0.0;
  double p = 1.0;  // of F under independent corrections
};

// Regression of the three columns of y on the features, pooled over the columns.
GroupFit regress(const Eigen::MatrixXd& features, const Eigen::MatrixXd& y) {
  const auto n = static_cast<double>(features.rows());
  const Eigen::MatrixXd beta = features.colPivHouseholderQr().solve(y);
  const double rss = (y - features * beta).squaredNorm();
  const double tss = (y.rowwise() - y.colwise().mean()).squaredNorm();
  GroupFit g;
  if (!(tss > 0.0)) return g;
  const double ess = std::max(tss - rss, 0.0);
  g.explained = ess / tss;
  const double df_model = 3.0 * (kRegressors - 1), df_residual = 3.0 * (n - kRegressors);
  g.f = rss > 0.0 ? (ess / df_model) / (rss / df_residual) : 0.0;
  g.p = rss > 0.0 ? boost::math::cdf(boost::math::complement(boost::math::fisher_f(df_model, df_residual), g.f)) : 0.0;
  return g;
}

}  // namespace

Eigen::MatrixXd pose_features(const std::vector<Eigen::Isometry3d>& flanges) {
  const std::size_t n = flanges.size();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& b : flanges) mean += b.translation() / static_cast<double>(std::max<std::size_t>(n, 1));
  Eigen::MatrixXd features(static_cast<Eigen::Index>(n), kRegressors);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d z = flanges[i].rotation().col(2);
    const Eigen::Vector3d t = (flanges[i].translation() - mean) / 100.0;
    features.row(static_cast<Eigen::Index>(i)) << 1.0, z.x(), z.y(), t.x(), t.y(), t.z();
  }
  return features;
}

PoseStructureResult test_pose_structure(const PoseStructureProblem& problem) {
  PoseStructureResult out;
  const std::size_t n = problem.flanges.size();
  if (n < kMinStructurePoses || problem.corrections.size() != n) return out;
  const Eigen::MatrixXd features = pose_features(problem.flanges);
  Eigen::MatrixXd rotation(static_cast<Eigen::Index>(n), 3), position(static_cast<Eigen::Index>(n), 3);
  for (std::size_t i = 0; i < n; ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    rotation.row(row) = problem.corrections[i].head<3>().transpose();
    position.row(row) = problem.corrections[i].tail<3>().transpose();
  }
  const GroupFit rot = regress(features, rotation);
  const GroupFit pos = regress(features, position);
  out.tested = true;
  out.rotation_f = rot.f;
  out.rotation_explained = rot.explained;
  out.position_f = pos.f;
  out.position_explained = pos.explained;
  out.rotation_p = rot.p;
  out.position_p = pos.p;
  out.structured = rot.f > problem.structured_f || pos.f > problem.structured_f;
  // Two groups tested: each at half the level.
  out.significant = out.structured || std::min(rot.p, pos.p) < problem.model_level / 2.0;
  return out;
}

std::string pose_structure_sentence(const PoseStructureResult& s, bool modelled) {
  const std::string seen = "the flange pose corrections follow the pose (the flange's tilt and position explain " +
                           fixed_text(100.0 * s.position_explained, 0) + " % of the position corrections, " +
                           fixed_text(100.0 * s.rotation_explained, 0) + " % of the rotation corrections; F " +
                           fixed_text(s.position_f, 1) + " and " + fixed_text(s.rotation_f, 1) +
                           ", about 1 for independent errors): the robot's pose errors have structure (joint "
                           "offsets, sag under the sensor's load)";
  if (modelled) {
    return seen +
           "; X was solved with that structure in the model (a pose error linear in the flange's tilt and "
           "position, its size estimated from the run) and the claimed 1-sigma includes it";
  }
  return seen +
         " that neither the covariance nor the jackknife sees in full, and it could not be modelled: allow "
         "for up to 2x the claimed translation 1-sigma";
}

}  // namespace handeye::calib
