// Solve times: bundle for 24 poses x 400 inlier points (target < 20 ms), the whole pipeline, the
// sign search (branch and bound on the refined rigid cost) for 5 to 40 poses (target < 1 s for 40)
// and for 5 poses within a few degrees, a refusal with its diagnosis, one arc fit.
#include "handeye/calib/bundle_solver.h"
#include "handeye/calib/calibration.h"
#include "handeye/calib/centres_solver.h"
#include "handeye/calib/sphere_arc.h"
#include "synthetic_cell.h"

#include <benchmark/benchmark.h>

namespace {

using namespace handeye::calib;

// Sphere points only, exactly `points` per pose spread over the visible arc.
synthetic::Capture arc_only_capture(std::size_t poses, std::size_t points) {
  synthetic::Scene scene;
  scene.table = false;
  scene.stem = false;
  scene.samples = 4000;
  synthetic::PosePlan plan;
  plan.count = poses;
  auto cap = synthetic::capture(scene, synthetic::plan_sensor_poses(scene, plan), synthetic::default_hand_eye(),
                                synthetic::RobotNoise{0.01, 0.005}, 1, 9);
  for (auto& pose : cap.dataset.poses) {
    auto& profile = pose.profiles.front();
    std::vector<Eigen::Vector2d> picked;
    for (std::size_t k = 0; k < points; ++k) picked.push_back(profile[k * profile.size() / points]);
    profile = picked;
  }
  return cap;
}

BundleProblem bundle_problem(const synthetic::Capture& cap) {
  CentresProblem cp;
  for (std::size_t i = 0; i < cap.dataset.poses.size(); ++i) {
    const auto arc = fit_sphere_arc({cap.dataset.poses[i].profiles.front(), 12.7, {}});
    CentreObservation o;
    o.flange = cap.dataset.poses[i].flange;
    o.circle_centre = arc.circle.centre;
    o.offset_mm = arc.offset_mm;
    o.circle_radius_mm = arc.circle.radius;
    cp.observations.push_back(o);
  }
  const CentresResult seed = solve_from_centres(cp);
  BundleProblem bp;
  for (const auto& pose : cap.dataset.poses) bp.poses.push_back({pose.flange, pose.profiles.front()});
  bp.initial_hand_eye = seed.hand_eye;
  bp.initial_sphere_centre = seed.sphere_centre_base;
  return bp;
}

void BM_Bundle24x400(benchmark::State& state) {
  const auto cap = arc_only_capture(24, 400);
  BundleProblem bp = bundle_problem(cap);
  bp.compute_covariance = state.range(0) != 0;
  for (auto _ : state) {
    auto r = solve_bundle(bp);
    benchmark::DoNotOptimize(r.hand_eye);
    state.counters["iterations"] = r.iterations;
  }
}
BENCHMARK(BM_Bundle24x400)->Arg(0)->Arg(1)->ArgName("covariance")->Unit(benchmark::kMillisecond);

void BM_Bundle24x400_NoRobotPriors(benchmark::State& state) {
  const auto cap = arc_only_capture(24, 400);
  BundleProblem bp = bundle_problem(cap);
  bp.robot = {0.0, 0.0};
  for (auto _ : state) benchmark::DoNotOptimize(solve_bundle(bp).hand_eye);
}
BENCHMARK(BM_Bundle24x400_NoRobotPriors)->Unit(benchmark::kMillisecond);

void BM_Calibrate24x400(benchmark::State& state) {
  const auto cap = arc_only_capture(24, 400);
  CalibrationOptions options;
  options.method = state.range(0) == 0 ? Method::bundle : Method::centres;
  for (auto _ : state) {
    auto r = calibrate(cap.dataset, options);
    if (!r.ok()) state.SkipWithError(r.reason.c_str());
    benchmark::DoNotOptimize(r.hand_eye);
  }
}
BENCHMARK(BM_Calibrate24x400)->Arg(0)->Arg(1)->ArgName("centres")->Unit(benchmark::kMillisecond);

CentresProblem sign_problem(std::size_t poses, double tilt_min = 15.0, double tilt_max = 30.0,
                            double yaw_span = 180.0) {
  synthetic::Scene scene;
  synthetic::PosePlan plan;
  plan.count = poses;
  plan.seed = 3;
  plan.tilt_min_deg = tilt_min;
  plan.tilt_max_deg = tilt_max;
  plan.yaw_span_deg = yaw_span;
  CentresProblem p;
  std::mt19937 rng(1);
  std::normal_distribution<double> gauss(0.0, 0.01);
  const auto x = synthetic::default_hand_eye();
  for (const auto& s : synthetic::plan_sensor_poses(scene, plan)) {
    const Eigen::Vector3d c = s.inverse() * scene.sphere_centre_base;
    CentreObservation o;
    o.flange = s * x.inverse();
    o.circle_centre = {c.x() + gauss(rng), c.z() + gauss(rng)};
    o.offset_mm = std::abs(c.y()) + gauss(rng);
    p.observations.push_back(o);
  }
  return p;
}

void BM_SignSearch(benchmark::State& state) {
  const CentresProblem p = sign_problem(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) {
    auto r = search_signs(p);
    benchmark::DoNotOptimize(r.signs);
    state.counters["assignments"] = static_cast<double>(r.assignments_evaluated);
    state.counters["next_best/best"] = r.next_best_cost_mm2 / r.best_cost_mm2;
  }
}
BENCHMARK(BM_SignSearch)
    ->Arg(5)
    ->Arg(8)
    ->Arg(12)
    ->Arg(13)
    ->Arg(24)
    ->Arg(40)
    ->ArgName("poses")
    ->Unit(benchmark::kMillisecond);

void BM_SignSearchNarrow(benchmark::State& state) {
  const CentresProblem p = sign_problem(static_cast<std::size_t>(state.range(0)), 2.0, 5.0, 5.0);
  for (auto _ : state) {
    auto r = search_signs(p);
    benchmark::DoNotOptimize(r.signs);
    state.counters["assignments"] = static_cast<double>(r.assignments_evaluated);
  }
}
BENCHMARK(BM_SignSearchNarrow)->Arg(5)->Arg(15)->ArgName("poses")->Unit(benchmark::kMillisecond);

// Positions in metres: the gate refuses, the diagnosis solves each usual mistake undone.
void BM_CalibrateRefusedWithDiagnosis(benchmark::State& state) {
  auto cap = arc_only_capture(12, 400);
  for (auto& pose : cap.dataset.poses) pose.flange.translation() /= 1000.0;
  for (auto _ : state) {
    auto r = calibrate(cap.dataset, {});
    if (r.status != CalibrationStatus::implausible) state.SkipWithError("not refused");
    benchmark::DoNotOptimize(r.hand_eye);
  }
}
BENCHMARK(BM_CalibrateRefusedWithDiagnosis)->Unit(benchmark::kMillisecond);

void BM_ArcFit(benchmark::State& state) {
  synthetic::Scene scene;
  scene.samples = static_cast<std::size_t>(state.range(0));
  scene.x_min_mm = -50;
  scene.x_max_mm = 50;
  scene.spikes = 3;
  synthetic::PosePlan plan;
  plan.count = 1;
  std::mt19937 rng(4);
  const auto pts = synthetic::render_profile(scene, synthetic::plan_sensor_poses(scene, plan).front(), rng);
  for (auto _ : state) benchmark::DoNotOptimize(fit_sphere_arc({pts, 12.7, {}}).circle);
}
BENCHMARK(BM_ArcFit)->Arg(400)->Arg(1280)->ArgName("samples")->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
