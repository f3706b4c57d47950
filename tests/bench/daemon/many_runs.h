#pragma once
// A state dir of many finished runs for the benches: each run directory with a run.json whose
// provenance is the size of a real run's (a configuration copy), numbered 1..count.
#include "handeye/io/atomic_file.h"
#include "handeye/run/run_store.h"

#include <filesystem>
#include <string>

namespace handeye::bench {

inline nlohmann::json run_sized_provenance() {
  nlohmann::json config = nlohmann::json::object();
  for (int i = 0; i < 120; ++i) config["setting_" + std::to_string(i)] = {{"value", i * 0.5}, {"unit", "mm"}};
  return {{"software", {{"version", "0.1.0"}}}, {"configuration", config}, {"sensor", {{"serial", 12345}}}};
}

// Writes `count` runs into state_dir (made when missing); the store it uses is closed on return.
inline void write_many_runs(const std::filesystem::path& state_dir, int count) {
  RunStore store(state_dir);
  const auto provenance = run_sized_provenance();
  for (int i = 0; i < count; ++i) {
    RunRecord r;
    r.id = "20261216T" + std::to_string(100000 + i) + "Z";
    r.sequence = static_cast<std::uint64_t>(i + 1);
    r.state = RunState::succeeded;
    r.started_utc = "2026-12-16T00:00:00Z";
    r.warnings = {"one warning of a typical length, naming a pose and a figure: 0.012 mm"};
    r.provenance = provenance;
    std::filesystem::create_directories(store.run_dir(r.id));
    write_file_atomically(store.run_dir(r.id) / "run.json", to_json(r).dump(2));
  }
}

}  // namespace handeye::bench
