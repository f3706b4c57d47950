#pragma once
// The runs handeyed keeps under <state_dir>/runs/<id>/:
//   run.json      what the run is and how it ended (state, times, counts, reason, summary)
//   dataset.json  the capture so far, in the format `handeye solve` reads (rewritten per pose)
//   result.json   the solver's result (calibration runs that solved) or the drift (verify runs)
//   run.log       the run's own log, one line per event, appended
// Every other file is replaced atomically (atomic_file.h), so a crash or SIGTERM at any instant
// leaves each of them whole: at worst the pose in flight is missing from dataset.json. run.log
// is appended line by line and synced when the run ends: a crash may lose its last lines, never
// an earlier one.
#include <nlohmann/json.hpp>

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace handeye {

enum class RunKind { calibration, verify };
const char* to_string(RunKind kind);
std::optional<RunKind> run_kind_from_string(const std::string& text);

enum class RunState { running, succeeded, failed, cancelled, interrupted };
const char* to_string(RunState state);
std::optional<RunState> run_state_from_string(const std::string& text);

struct RunRecord {
  std::string id;
  RunKind kind = RunKind::calibration;
  RunState state = RunState::running;
  std::string started_utc;
  std::string finished_utc;  // empty while running
  std::string reason;        // why it failed, was cancelled or interrupted
  std::string plan_source;
  std::size_t planned_poses = 0;
  std::size_t recorded_poses = 0;
  std::size_t skipped_poses = 0;
  std::vector<std::string> warnings;
  nlohmann::json summary;  // a few headline figures of the result (null until there is one)
};

nlohmann::json to_json(const RunRecord& record);
// Throws std::runtime_error naming the field.
RunRecord run_record_from_json(const nlohmann::json& json);

// "2026-12-12T13:52:16Z"
std::string utc_now_iso8601();

// Whether `id` may name a run directory (letters, digits, '-', '_', '.', not starting with '.').
bool valid_run_id(const std::string& id);

class RunStore {
 public:
  // Creates <state_dir>/runs when missing. Throws std::runtime_error when it cannot.
  explicit RunStore(std::filesystem::path state_dir);

  const std::filesystem::path& runs_dir() const { return runs_dir_; }
  std::filesystem::path run_dir(const std::string& id) const { return runs_dir_ / id; }

  // Makes a fresh run directory; ids sort by start time ("20261212T135216Z", "-2" on a clash).
  std::string create_run();

  // Runs left "running" by a daemon that died are marked interrupted; returns their ids.
  std::vector<std::string> recover_interrupted();

  // Newest first. Unreadable run directories are skipped (and logged).
  std::vector<RunRecord> list() const;
  std::optional<RunRecord> load(const std::string& id) const;
  std::optional<nlohmann::json> load_result(const std::string& id) const;
  // The newest run of `kind` that succeeded.
  std::optional<RunRecord> latest_succeeded(RunKind kind = RunKind::calibration) const;

 private:
  std::filesystem::path runs_dir_;
};

// Writer of one run's files; every write_* replaces its file atomically. The write_* calls may run
// on a worker thread (one at a time) while log() runs on the event loop.
class RunFiles {
 public:
  RunFiles(const RunStore& store, std::string id);
  ~RunFiles();
  RunFiles(const RunFiles&) = delete;
  RunFiles& operator=(const RunFiles&) = delete;

  const std::string& id() const { return id_; }
  const std::filesystem::path& dir() const { return dir_; }

  void write_record(const RunRecord& record);
  void write_dataset(const nlohmann::json& dataset);
  void write_result(const nlohmann::json& result);
  void write_plan(const nlohmann::json& plan);
  // Appends "<UTC time> <level> <message>" to run.log (one write, no sync).
  void log(const std::string& level, const std::string& message);
  // Syncs run.log to the disk (at the end of a run).
  void sync_log();

 private:
  std::string id_;
  std::filesystem::path dir_;
  int log_fd_ = -1;
};

}  // namespace handeye
