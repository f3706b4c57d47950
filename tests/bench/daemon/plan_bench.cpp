// Planning for an accuracy, measured in the simulated cell: for each seed a cell whose true X and
// sphere are drawn a few mm and degrees off the configured ones (as a real bracket and fixture are
// off their drawings), handeyed's service in this process, and two calibration runs driven over
// the control socket as `handeye calibrate` does:
//   fixed:  the configured recipe (15 poses, two stages);
//   chosen: `handeye plan --choose --target` for the 1-sigma the fixed plan reached (claimed,
//           largest axis, RMS over the seeds).
// Printed: the predictions before any motion, then per plan the poses, the cell time (the run's
// own clock, from its start to its last capture: at --speedup 1 the time a real cell takes), the
// claimed 1-sigma against the predicted, and the real error against both.
//
//   build/bench/plan_bench [--seeds 20] [--speedup 1] [--config config/sim.json]
#include "handeye/calib/plausibility.h"
#include "handeye/io/config.h"
#include "handeye/rpc/client.h"
#include "handeye/run/plan_prediction.h"
#include "handeye/run/pose_plan.h"
#include "handeye/service/service.h"
#include "handeye/sim/cell.h"
#include "handeye/sim/truth_check.h"
#include "support/cell_and_service.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <Eigen/Geometry>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace handeye {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

double largest(const std::array<double, 3>& v) {
  return *std::max_element(v.begin(), v.end());
}
double norm(const std::array<double, 3>& v) {
  return std::hypot(v[0], v[1], v[2]);
}

// The truth of one seed: X and the sphere off the configured ones by N(0, 1.5 mm) per axis and a
// rotation of N(0, 1 deg) per axis (the simulated cell's default scene is 2.1 deg off).
sensor_model::Scene scene_of(const Config& config, std::uint64_t seed) {
  std::mt19937_64 rng(seed * 7919 + 13);
  std::normal_distribution<double> mm(0.0, 1.5), deg(0.0, 1.0);
  sensor_model::Scene scene;
  const auto& nominal = config.calibration.nominal_hand_eye;
  Eigen::Quaterniond q(nominal.quaternion[0], nominal.quaternion[1], nominal.quaternion[2], nominal.quaternion[3]);
  const Eigen::Vector3d w(deg(rng), deg(rng), deg(rng));
  q = q * Eigen::Quaterniond(Eigen::AngleAxisd(w.norm() * M_PI / 180.0, w.normalized()));
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  scene.true_hand_eye.quaternion = {q.w(), q.x(), q.y(), q.z()};
  for (int i = 0; i < 3; ++i) {
    scene.true_hand_eye.position_mm[i] = nominal.position_mm[i] + mm(rng);
    scene.sphere.center_base_mm[i] = config.calibration.sphere_center_base_mm[i] + mm(rng);
  }
  scene.sphere.radius_mm = config.calibration.sphere_radius_mm;
  return scene;
}

struct Outcome {
  bool ok = false;
  std::string reason;
  std::vector<std::string> warnings;
  int poses = 0;
  double cell_time_s = 0.0;
  sim::TruthComparison truth;
};

struct Tally {
  std::vector<Outcome> runs;
  int failed() const {
    return static_cast<int>(std::count_if(runs.begin(), runs.end(), [](const Outcome& o) { return !o.ok; }));
  }
  // Mean over the successful runs of f.
  template <class F>
  double mean(F f) const {
    double s = 0.0;
    int n = 0;
    for (const auto& o : runs) {
      if (!o.ok) continue;
      s += f(o);
      ++n;
    }
    return n > 0 ? s / n : 0.0;
  }
  // sqrt(mean of f^2): an RMS over the successful runs.
  template <class F>
  double rms(F f) const {
    return std::sqrt(mean([&](const Outcome& o) { return f(o) * f(o); }));
  }
};

using testing::CellAndService;

Outcome calibrate(const CellAndService& cell, const sensor_model::Scene& scene, const json& params) {
  rpc::Client c(cell.socket(), 600s);
  c.call("subscribe", {{"topics", {"run.finished"}}});
  const std::string id = c.call("calibration.start", params)["run"];
  json finished;
  for (;;) {
    auto m = c.next_message(1s);
    if (m && m->value("method", "") == "run.finished") {
      finished = (*m)["params"];
      break;
    }
  }
  Outcome o;
  for (const auto& w : finished.value("warnings", json::array())) o.warnings.push_back(w.get<std::string>());
  const json result = c.call("calibration.result", {{"run", id}})["result"];
  if (finished.value("state", "") != "succeeded") {
    o.reason = finished.value("reason", "");
    return o;
  }
  o.ok = true;
  o.poses = result["run"].value("poses_used", 0);
  o.cell_time_s = result["run"].value("cell_time_s", 0.0);
  o.truth = sim::compare_with_truth(scene, result);
  return o;
}

void print_row(const char* name, const Tally& t, const PlanPrediction& predicted) {
  const auto& p = predicted.predicted.uncertainty;
  const double claimed_t = t.rms([](const Outcome& o) { return largest(o.truth.position_std_mm); });
  const double claimed_r = t.rms([](const Outcome& o) { return largest(o.truth.rotation_std_deg); });
  // The real error against the claim: RMS of the 3-D error over RMS of the claimed 3-D 1-sigma.
  const double error_t = t.rms([](const Outcome& o) { return o.truth.translation_error_norm_mm; });
  const double error_r = t.rms([](const Outcome& o) { return o.truth.rotation_error_deg_total; });
  const double claim_norm_t = t.rms([](const Outcome& o) { return o.truth.position_std_norm_mm; });
  const double claim_norm_r = t.rms([](const Outcome& o) { return o.truth.rotation_std_norm_deg; });
  std::cout << fmt::format(
      "| {} | {:.1f} | {:.1f} s ({:.1f} s predicted) | {:.4f} mm, {:.4f} deg | {:.4f} mm, {:.4f} deg | {:.2f}, {:.2f} "
      "| "
      "{:.4f} mm, {:.4f} deg | {:.2f}, {:.2f} | {:.2f}, {:.2f} | {} |\n",
      name, t.mean([](const Outcome& o) { return o.poses; }), t.mean([](const Outcome& o) { return o.cell_time_s; }),
      predicted.time.total_s, largest(p.position_std_mm), largest(p.rotation_std_deg), claimed_t, claimed_r,
      largest(p.position_std_mm) / claimed_t, largest(p.rotation_std_deg) / claimed_r, error_t, error_r,
      error_t / claim_norm_t, error_r / claim_norm_r, error_t / norm(p.position_std_mm),
      error_r / norm(p.rotation_std_deg), t.failed());
}

int run(int argc, char** argv) {
  int seeds = 20;
  bool verbose = false;
  double speedup = 1.0;
  std::string config_file = std::string(HANDEYE_SOURCE_DIR) + "/config/sim.json";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--verbose")
      verbose = std::string(argv[i + 1]) == "1";
    else if (a == "--seeds")
      seeds = std::atoi(argv[i + 1]);
    else if (a == "--speedup")
      speedup = std::atof(argv[i + 1]);
    else if (a == "--config")
      config_file = argv[i + 1];
    else {
      std::cerr << "usage: plan_bench [--seeds N] [--speedup K] [--config FILE]\n";
      return 2;
    }
  }
  spdlog::set_level(spdlog::level::err);
  const Config config = load_config_file(config_file);
  const PredictionNoise noise = configured_noise(config);
  const PosePlan fixed = make_pose_plan(config.calibration, config.robot);
  const PlanPrediction fixed_predicted = predict_plan(fixed, config, noise);
  const auto& fp = fixed_predicted.predicted.uncertainty;
  std::cout << fmt::format("fixed plan: {} poses, predicted {:.4f} mm, {:.4f} deg, {:.1f} s\n", fixed.poses.size(),
                           largest(fp.position_std_mm), largest(fp.rotation_std_deg), fixed_predicted.time.total_s);

  const auto root = std::filesystem::temp_directory_path() / ("handeye-plan-bench-" + std::to_string(::getpid()));
  // Each plan in a fresh cell of each seed: the same truth and noise draws for both.
  auto run_seeds = [&](const char* name, const json& params, Tally& tally) {
    for (int seed = 1; seed <= seeds; ++seed) {
      const sensor_model::Scene scene = scene_of(config, static_cast<std::uint64_t>(seed));
      CellAndService cell(config, scene, static_cast<std::uint64_t>(seed), speedup,
                          root / (name + std::to_string(seed)));
      cell.wait_ready();
      tally.runs.push_back(calibrate(cell, scene, params));
      const auto& o = tally.runs.back();
      std::cerr << fmt::format(
          "{} seed {:2}: {} {:2} poses {:5.1f} s, claimed {:.4f} mm {:.4f} deg, error {:.4f} mm {:.4f} deg\n", name,
          seed, o.ok ? "ok    " : "FAILED", o.poses, o.cell_time_s, largest(o.truth.position_std_mm),
          largest(o.truth.rotation_std_deg), o.truth.translation_error_norm_mm, o.truth.rotation_error_deg_total);
      if (verbose) {
        for (const auto& w : o.warnings) std::cerr << "  " << w << "\n";
      }
      if (!o.ok) std::cerr << "  " << o.reason << "\n";
    }
  };
  Tally fixed_runs, chosen_runs;
  run_seeds("fixed", json::object(), fixed_runs);
  // The 1-sigma the fixed recipe reaches (claimed, largest axis, RMS over the seeds) is the target
  // the chosen plan is made for.
  const calib::Tolerance target{fixed_runs.rms([](const Outcome& o) { return largest(o.truth.position_std_mm); }),
                                fixed_runs.rms([](const Outcome& o) { return largest(o.truth.rotation_std_deg); })};
  const ChosenPlan chosen = choose_plan(config, noise, {30, target});
  std::cout << fmt::format(
      "the fixed plan reached {:.4f} mm, {:.4f} deg; chosen for it: {} poses (target {}), predicted "
      "{:.4f} mm, {:.4f} deg, {:.1f} s; {} candidates of {} designs\n",
      target.position_mm, target.rotation_deg, chosen.plan.poses.size(),
      chosen.target_reached ? "reached" : "NOT reached",
      largest(chosen.prediction.predicted.uncertainty.position_std_mm),
      largest(chosen.prediction.predicted.uncertainty.rotation_std_deg), chosen.prediction.time.total_s,
      chosen.candidates.kept, chosen.candidates.designs);
  run_seeds("chosen", {{"plan", to_json(chosen.plan)}}, chosen_runs);
  std::filesystem::remove_all(root);

  std::cout << fmt::format("\n{} seeds, speed-up {:g}; 1-sigma figures are the largest axis (RMS over the seeds)\n\n",
                           seeds, speedup);
  std::cout
      << "| plan | poses | cell time | predicted 1-sigma | claimed 1-sigma | predicted / claimed | RMS error (3-D) | "
         "error / claimed | error / predicted | failed |\n|---|---|---|---|---|---|---|---|---|---|\n";
  print_row("fixed recipe", fixed_runs, fixed_predicted);
  print_row("chosen for the recipe's 1-sigma", chosen_runs, chosen.prediction);
  const double time_ratio = chosen_runs.mean([](const Outcome& o) { return o.cell_time_s; }) /
                            fixed_runs.mean([](const Outcome& o) { return o.cell_time_s; });
  std::cout << fmt::format("\nchosen / fixed cell time: {:.2f}\n", time_ratio);
  return 0;
}

}  // namespace
}  // namespace handeye

int main(int argc, char** argv) {
  try {
    return handeye::run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "plan_bench: " << e.what() << "\n";
    return 1;
  }
}
