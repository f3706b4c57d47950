// The run store with many runs: RunStore::list() over 5000 run directories, each run.json with a
// provenance the size of a real run's (a configuration copy), as runs.list and the prune call it.
//   BM_ListCold: a fresh store each time: every run.json read and parsed (what a start pays).
//   BM_ListWarm: the same store again: the directory read and each run.json stat'ed, none parsed.
//   BM_ListAfterOneRunWrote: one run.json replaced between lists (a run going): one file parsed.
//   BM_ListNewest20:  what runs.list asks by default: the newest 20 of the 5000 copied out.
// build/bench/run_store_bench [--benchmark_filter=...]; the state dir is made under /tmp.

#include "handeye/io/atomic_file.h"
#include "handeye/run/run_store.h"
#include "many_runs.h"

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>

namespace fs = std::filesystem;

namespace {

constexpr int kRuns = 5000;

const fs::path& state_dir() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("handeye-run-store-bench-" + std::to_string(::getpid()));
    fs::remove_all(d);
    handeye::bench::write_many_runs(d, kRuns);
    return d;
  }();
  return dir;
}

void BM_ListCold(benchmark::State& state) {
  const auto& dir = state_dir();
  for (auto _ : state) {
    handeye::RunStore store(dir);  // its constructor lists once: the cold read
    benchmark::DoNotOptimize(store.list().size());
  }
  state.counters["runs"] = kRuns;
}
BENCHMARK(BM_ListCold)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_ListWarm(benchmark::State& state) {
  handeye::RunStore store(state_dir());
  for (auto _ : state) benchmark::DoNotOptimize(store.list().size());
  state.counters["runs"] = kRuns;
}
BENCHMARK(BM_ListWarm)->Unit(benchmark::kMillisecond);

void BM_ListAfterOneRunWrote(benchmark::State& state) {
  handeye::RunStore store(state_dir());
  const auto records = store.list();
  handeye::RunRecord going = *store.load(records.front().id);
  for (auto _ : state) {
    state.PauseTiming();
    going.recorded_poses += 1;
    handeye::write_file_atomically(store.run_dir(going.id) / "run.json", handeye::to_json(going).dump(2));
    state.ResumeTiming();
    benchmark::DoNotOptimize(store.list().size());
  }
}
BENCHMARK(BM_ListAfterOneRunWrote)->Unit(benchmark::kMillisecond);

void BM_ListNewest20(benchmark::State& state) {
  handeye::RunStore store(state_dir());
  for (auto _ : state) benchmark::DoNotOptimize(store.list(20).size());
}
BENCHMARK(BM_ListNewest20)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  fs::remove_all(state_dir());
  return 0;
}
