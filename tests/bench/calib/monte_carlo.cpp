// Monte Carlo accuracy of X on 15 well-spread poses (R 12.7 mm, one profile of 400 samples per
// pose with table and stem), in two noise cases:
//   (a) range noise 0.02 mm only: RMS error of both methods against the Cramer-Rao bound;
//   (b) plus robot repeatability 0.01 mm / 0.005 deg per axis: RMS error against the claimed
//       1-sigma (the solver is told the robot's repeatability).
//   (d) a robot noisier than stated (2x, 5x, 10x the 0.01 mm / 0.005 deg it is told, white) and
//       pose errors with structure (joint offsets, a sag, drawn per trial, on top of the stated
//       white noise): the pose noise estimated from the run, the structure modelled where the
//       corrections follow the pose, and the jackknife, against the real error.
//   (c) few or narrow poses (5 poses; orientations within a few degrees) over seeds: how often the
//       solve is accepted, refused, and whether an accepted X ever has a wrong sign or an error
//       beyond 3x its claimed 1-sigma.
//   calib_monte_carlo [--trials N] [--seeds N] [--cases abdc]   (default 100, 100, all cases)
#include "handeye/calib/calibration.h"
#include "synthetic_cell.h"

#include <Eigen/Dense>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <numbers>
#include <string>

namespace {

using namespace handeye::calib;
constexpr double kDeg = 180.0 / std::numbers::pi;

struct Tally {
  double t_sq = 0, r_sq = 0, claimed_t_sq = 0, claimed_r_sq = 0, cov_t_sq = 0, cov_r_sq = 0;
  int n = 0, failed = 0;
  int structured = 0;  // solves warned that the pose corrections follow the pose
  int modelled = 0;    // solves whose X has the corrections' structure in the model
  double seconds = 0;
  void add(const CalibrationResult& r, const synthetic::Capture& cap) {
    if (!r.ok()) {
      ++failed;
      return;
    }
    structured += r.pose_structure.structured ? 1 : 0;
    modelled += r.structured_error.applied ? 1 : 0;
    t_sq += (r.hand_eye.translation() - cap.hand_eye.translation()).squaredNorm();
    const double a = Eigen::AngleAxisd(cap.hand_eye.rotation().transpose() * r.hand_eye.rotation()).angle() * kDeg;
    r_sq += a * a;
    const auto& u = r.claimed;
    const auto& cov = r.uncertainty;
    for (int k = 0; k < 3; ++k) {
      claimed_t_sq += u.position_std_mm[k] * u.position_std_mm[k];
      claimed_r_sq += u.rotation_std_deg[k] * u.rotation_std_deg[k];
      cov_t_sq += cov.position_std_mm[k] * cov.position_std_mm[k];
      cov_r_sq += cov.rotation_std_deg[k] * cov.rotation_std_deg[k];
    }
    ++n;
  }
  double rms_t() const { return std::sqrt(t_sq / n); }
  double rms_r() const { return std::sqrt(r_sq / n); }
  double sigma_t() const { return std::sqrt(claimed_t_sq / n); }
  double sigma_r() const { return std::sqrt(claimed_r_sq / n); }
  double cov_t() const { return std::sqrt(cov_t_sq / n); }
  double cov_r() const { return std::sqrt(cov_r_sq / n); }
};

// Cramer-Rao bound for (rotation of X, t_X, c) with the radius known, from range (z) noise on
// the sphere points a fit would use (incidence <= 75 deg): z = f(x; theta) + e, and
// df/dtheta = -(dg/dtheta) / (dg/dz) for g = |B X (x, 0, z) - c| - R.
std::pair<double, double> cramer_rao(const synthetic::Scene& scene, const std::vector<Eigen::Isometry3d>& sensors,
                                     const Eigen::Isometry3d& x, double sigma) {
  synthetic::Scene clean = scene;
  clean.range_noise_mm = 0.0;
  clean.spikes = 0;
  clean.table = clean.stem = false;
  Eigen::Matrix<double, 9, 9> info = Eigen::Matrix<double, 9, 9>::Zero();
  std::mt19937 rng(0);
  const double min_cos = std::cos(75.0 / kDeg);
  for (const auto& s : sensors) {
    const Eigen::Isometry3d b = s * x.inverse();
    for (const auto& pt : synthetic::render_profile(clean, s, rng)) {
      const Eigen::Vector3d q(pt.x(), 0.0, pt.y());
      const Eigen::Vector3d u = s * q - scene.sphere_centre_base;
      const Eigen::Vector3d n = u.normalized();
      const double nz = n.dot(s.rotation().col(2));
      if (nz < min_cos) continue;
      Eigen::Matrix<double, 1, 9> dg;
      const Eigen::Vector3d lever = x.rotation() * q;
      Eigen::Matrix3d skew;
      skew << 0, -lever.z(), lever.y(), lever.z(), 0, -lever.x(), -lever.y(), lever.x(), 0;
      dg.segment<3>(0) = -n.transpose() * b.rotation() * skew;
      dg.segment<3>(3) = n.transpose() * b.rotation();
      dg.segment<3>(6) = -n.transpose();
      const Eigen::Matrix<double, 1, 9> df = -dg / nz;
      info += df.transpose() * df / (sigma * sigma);
    }
  }
  const Eigen::Matrix<double, 9, 9> cov = info.inverse();
  return {std::sqrt(cov.block<3, 3>(3, 3).trace()), std::sqrt(cov.block<3, 3>(0, 0).trace()) * kDeg};
}

void print(const char* label, const Tally& t) {
  std::printf(
      "  %-34s RMS error %.4f mm %.5f deg | claimed 1-sigma %.4f mm %.5f deg | ratio %.2f %.2f | covariance "
      "alone %.4f mm %.5f deg, ratio %.2f %.2f | structure warned %d, modelled %d | %.1f ms/solve%s\n",
      label, t.rms_t(), t.rms_r(), t.sigma_t(), t.sigma_r(), t.rms_t() / t.sigma_t(), t.rms_r() / t.sigma_r(),
      t.cov_t(), t.cov_r(), t.rms_t() / t.cov_t(), t.rms_r() / t.cov_r(), t.structured, t.modelled,
      1000.0 * t.seconds / std::max(t.n + t.failed, 1),
      t.failed ? (" (" + std::to_string(t.failed) + " failed)").c_str() : "");
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // each case as it ends: a long run is read while it goes
  int trials = 100, seeds = 100;
  std::string cases = "abdc";
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--trials") == 0) trials = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--seeds") == 0) seeds = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--cases") == 0) cases = argv[i + 1];
  }
  const auto wanted = [&](char c) { return cases.find(c) != std::string::npos; };
  synthetic::Scene scene;
  scene.samples = 400;
  scene.range_noise_mm = 0.02;
  synthetic::PosePlan plan;
  plan.count = 15;
  plan.seed = 7;
  const auto sensors = synthetic::plan_sensor_poses(scene, plan);
  const auto x = synthetic::default_hand_eye();

  struct Variant {
    const char* label;
    Method method;
    RobotRepeatability told;
    bool model_pose_structure = true;
  };
  const auto run_case = [&](const char* title, synthetic::RobotNoise robot, const std::vector<Variant>& variants,
                            const synthetic::StructuredRobotError* structured = nullptr) {
    std::printf(
        "%s (%d trials, 15 poses, R 12.7 mm, 400 samples/profile, range noise 0.02 mm, robot %.3f mm %.4f deg)\n",
        title, trials, robot.position_mm, robot.rotation_deg);
    std::vector<Tally> tallies(variants.size());
    for (int t = 0; t < trials; ++t) {
      auto cap = synthetic::capture(scene, sensors, x, robot, 1, 1000u + static_cast<std::uint32_t>(t));
      if (structured != nullptr) {
        // Drawn per trial: the size in the struct, the values from the trial's seed.
        const auto seed = 1000u + static_cast<std::uint32_t>(t);
        synthetic::apply_structured_error(
            cap, structured->sag_gain_deg > 0 ? synthetic::random_sag(structured->sag_gain_deg, seed)
                                              : synthetic::random_joint_offsets(structured->joint2_offset_deg, seed));
      }
      for (std::size_t v = 0; v < variants.size(); ++v) {
        CalibrationOptions options;
        options.method = variants[v].method;
        options.robot = variants[v].told;
        options.model_pose_structure = variants[v].model_pose_structure;
        options.accept_beyond_tolerance = true;  // the honesty of the claim is the question here
        const auto start = std::chrono::steady_clock::now();
        const auto r = calibrate(cap.dataset, options);
        tallies[v].seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        tallies[v].add(r, cap);
      }
    }
    for (std::size_t v = 0; v < variants.size(); ++v) print(variants[v].label, tallies[v]);
    return tallies;
  };

  if (wanted('a')) {
    const auto [crb_t, crb_r] = cramer_rao(scene, sensors, x, scene.range_noise_mm);
    const auto a = run_case("(a) range noise only", {0.0, 0.0},
                            {{"bundle, told robot sigma 0", Method::bundle, {0.0, 0.0}},
                             {"bundle, default robot sigma", Method::bundle, {0.01, 0.005}},
                             {"centres, told robot sigma 0", Method::centres, {0.0, 0.0}}});
    std::printf("  %-34s           %.4f mm %.5f deg\n", "Cramer-Rao bound at the truth", crb_t, crb_r);
    std::printf("  bundle / bound: %.2f (translation) %.2f (rotation); centres / bound: %.2f %.2f\n",
                a[0].rms_t() / crb_t, a[0].rms_r() / crb_r, a[2].rms_t() / crb_t, a[2].rms_r() / crb_r);
  }
  if (wanted('b')) {
    run_case("(b) range noise + robot repeatability", {0.01, 0.005},
             {{"bundle, told 0.01 mm 0.005 deg", Method::bundle, {0.01, 0.005}},
              {"centres, told 0.01 mm 0.005 deg", Method::centres, {0.01, 0.005}},
              {"bundle, told robot sigma 0", Method::bundle, {0.0, 0.0}}});
  }

  if (wanted('d')) {
    for (double factor : {2.0, 5.0, 10.0}) {
      const std::string title = "(d) robot " + std::to_string(static_cast<int>(factor)) + "x noisier than stated";
      run_case(title.c_str(), {0.01 * factor, 0.005 * factor},
               {{"bundle, told 0.01 mm 0.005 deg", Method::bundle, {0.01, 0.005}},
                {"centres, told 0.01 mm 0.005 deg", Method::centres, {0.01, 0.005}}});
    }
    synthetic::StructuredRobotError joints, sag;
    joints.joint2_offset_deg = 0.05;
    sag.sag_gain_deg = 0.02;
    const std::vector<Variant> structured_variants{
        {"bundle, told 0.01 mm 0.005 deg", Method::bundle, {0.01, 0.005}},
        {"bundle, structure not modelled", Method::bundle, {0.01, 0.005}, false},
        {"centres, told 0.01 mm 0.005 deg", Method::centres, {0.01, 0.005}}};
    run_case("(d) joint 2, 3 offsets ~ N(0, 0.05 deg) per trial, plus", {0.01, 0.005}, structured_variants, &joints);
    run_case("(d) tilt-dependent sag, gain ~ N(0, 0.02 deg) per trial, plus", {0.01, 0.005}, structured_variants, &sag);
  }

  if (!wanted('c')) return 0;
  struct Set {
    const char* label;
    std::size_t poses;
    double tilt_min, tilt_max, yaw_span;
  };
  std::printf(
      "(c) few or narrow poses (%d seeds each, 80 samples x 2 profiles, range 0.02 mm, robot 0.01 mm 0.005 deg)\n",
      seeds);
  for (const Set& set : {Set{"5 poses, tilts 15-30 deg", 5, 15, 30, 180}, Set{"5 poses within 2-5 deg", 5, 2, 5, 5},
                         Set{"15 poses within 3-8 deg", 15, 3, 8, 10}, Set{"8 poses, tilts 5-10 deg", 8, 5, 10, 30}}) {
    for (bool accept : {false, true}) {
      int ok = 0, wrong_sign = 0, beyond_3_sigma = 0;
      std::map<std::string, int> refused;
      double seconds = 0.0;
      for (int seed = 1; seed <= seeds; ++seed) {
        synthetic::Scene sc;
        synthetic::PosePlan pl;
        pl.count = set.poses;
        pl.seed = static_cast<std::uint32_t>(seed);
        pl.tilt_min_deg = set.tilt_min;
        pl.tilt_max_deg = set.tilt_max;
        pl.yaw_span_deg = set.yaw_span;
        const auto cap = synthetic::capture(sc, synthetic::plan_sensor_poses(sc, pl), x, {0.01, 0.005}, 2,
                                            static_cast<std::uint32_t>(seed) + 100u);
        CalibrationOptions options;
        options.accept_beyond_tolerance = accept;
        const auto start = std::chrono::steady_clock::now();
        const auto r = calibrate(cap.dataset, options);
        seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (!r.ok()) {
          ++refused[to_string(r.status)];
          continue;
        }
        ++ok;
        bool wrong = false;
        for (std::size_t i = 0; i < set.poses; ++i) {
          wrong = wrong || r.poses[i].y_sign != (cap.true_centres_sensor[i].y() > 0 ? 1 : -1);
        }
        wrong_sign += wrong ? 1 : 0;
        const auto& u = r.uncertainty;
        const double st = std::hypot(u.position_std_mm[0], u.position_std_mm[1], u.position_std_mm[2]);
        const double sr = std::hypot(u.rotation_std_deg[0], u.rotation_std_deg[1], u.rotation_std_deg[2]);
        const double et = (r.hand_eye.translation() - cap.hand_eye.translation()).norm();
        const double er = Eigen::AngleAxisd(cap.hand_eye.rotation().transpose() * r.hand_eye.rotation()).angle() * kDeg;
        beyond_3_sigma += (et > 3.0 * st || er > 3.0 * sr) ? 1 : 0;
      }
      std::string why;
      for (const auto& [status, count] : refused) why += " " + status + ": " + std::to_string(count) + ";";
      std::printf("  %-26s %-17s accepted %3d (wrong sign %d, error > 3x claimed %d); refused%s %.0f ms/solve\n",
                  set.label, accept ? "accept-tolerance" : "default", ok, wrong_sign, beyond_3_sigma,
                  why.empty() ? " 0;" : why.c_str(), 1000.0 * seconds / seeds);
    }
  }
  return 0;
}
