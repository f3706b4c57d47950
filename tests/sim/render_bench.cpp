// Time to render one 1280-point Gocator 2340 profile of the simulated cell (the mock sensor
// renders one per frame, 200 per second by default). Google Benchmark; run by hand.
#include "handeye/sensor_model/profile_renderer.h"
#include "sim_test_support.h"

#include <benchmark/benchmark.h>

namespace {

using namespace handeye::sensor_model;

void render(benchmark::State& state, bool noise, double tilt_deg) {
  Scene scene;
  scene.noise.enabled = noise;
  const Eigen::Isometry3d flange = testing::flange_for(
      scene, testing::sensor_seeing(scene, testing::upright_sensor(tilt_deg, tilt_deg / 2), {10, 6, 0}));
  std::mt19937_64 rng(1);
  std::size_t points = 0;
  for (auto _ : state) {
    const SimProfile p = render_profile(scene, flange, &rng);
    points += p.valid_points();
    benchmark::DoNotOptimize(p.z_mm.data());
  }
  state.counters["points_per_profile"] = static_cast<double>(points) / static_cast<double>(state.iterations());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}

void BM_RenderExactUpright(benchmark::State& s) {
  render(s, false, 0.0);
}
void BM_RenderNoisyUpright(benchmark::State& s) {
  render(s, true, 0.0);
}
void BM_RenderNoisyTilted(benchmark::State& s) {
  render(s, true, 22.0);
}
BENCHMARK(BM_RenderExactUpright)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RenderNoisyUpright)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RenderNoisyTilted)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
