#include "handeye/run/run_store.h"

#include "handeye/io/atomic_file.h"
#include "handeye/io/bounded_file.h"
#include "handeye/io/json_reader.h"

#include <spdlog/spdlog.h>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <algorithm>
#include <chrono>
#include <ctime>

namespace handeye {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// A run's file, or nothing when it is missing, not a regular file, too large or not JSON.
std::optional<json> read_json_file(const fs::path& file) {
  std::string text;
  try {
    text = read_regular_file(file, kMaxJsonFileBytes, "run file");
  } catch (const InputError&) {
    return std::nullopt;
  }
  json value = json::parse(text, nullptr, false);
  if (value.is_discarded()) return std::nullopt;
  return value;
}

std::string utc_format(const char* format) {
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&now, &tm);
  char text[64];
  std::strftime(text, sizeof(text), format, &tm);
  return text;
}

}  // namespace

const char* to_string(RunState state) {
  switch (state) {
    case RunState::running: return "running";
    case RunState::succeeded: return "succeeded";
    case RunState::failed: return "failed";
    case RunState::cancelled: return "cancelled";
    case RunState::interrupted: return "interrupted";
  }
  return "unknown";
}

std::optional<RunState> run_state_from_string(const std::string& text) {
  for (auto s : {RunState::running, RunState::succeeded, RunState::failed, RunState::cancelled, RunState::interrupted}) {
    if (text == to_string(s)) return s;
  }
  return std::nullopt;
}

std::string utc_now_iso8601() { return utc_format("%Y-%m-%dT%H:%M:%SZ"); }

const char* to_string(RunKind kind) { return kind == RunKind::verify ? "verify" : "calibration"; }

std::optional<RunKind> run_kind_from_string(const std::string& text) {
  if (text == "calibration") return RunKind::calibration;
  if (text == "verify") return RunKind::verify;
  return std::nullopt;
}

bool valid_run_id(const std::string& id) {
  if (id.empty() || id.size() > 64 || id.front() == '.') return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '-' || c == '_' ||
           c == '.';
  });
}

json to_json(const RunRecord& r) {
  return {{"id", r.id},
          {"kind", to_string(r.kind)},
          {"state", to_string(r.state)},
          {"started_utc", r.started_utc},
          {"finished_utc", r.finished_utc},
          {"reason", r.reason},
          {"plan_source", r.plan_source},
          {"planned_poses", r.planned_poses},
          {"recorded_poses", r.recorded_poses},
          {"skipped_poses", r.skipped_poses},
          {"warnings", r.warnings},
          {"summary", r.summary}};
}

RunRecord run_record_from_json(const json& j) {
  RunRecord r;
  try {
    r.id = j.at("id").get<std::string>();
    const auto kind = run_kind_from_string(j.value("kind", std::string("calibration")));
    if (!kind) throw std::runtime_error("kind: unknown value " + j.at("kind").dump());
    r.kind = *kind;
    const auto state = run_state_from_string(j.at("state").get<std::string>());
    if (!state) throw std::runtime_error("state: unknown value " + j.at("state").dump());
    r.state = *state;
    r.started_utc = j.value("started_utc", std::string());
    r.finished_utc = j.value("finished_utc", std::string());
    r.reason = j.value("reason", std::string());
    r.plan_source = j.value("plan_source", std::string());
    r.planned_poses = j.value("planned_poses", std::size_t{0});
    r.recorded_poses = j.value("recorded_poses", std::size_t{0});
    r.skipped_poses = j.value("skipped_poses", std::size_t{0});
    r.warnings = j.value("warnings", std::vector<std::string>{});
    r.summary = j.value("summary", json());
  } catch (const json::exception& e) {
    throw std::runtime_error(std::string("run.json: ") + e.what());
  }
  return r;
}

RunStore::RunStore(fs::path state_dir) : runs_dir_(std::move(state_dir) / "runs") {
  std::error_code ec;
  fs::create_directories(runs_dir_, ec);
  if (ec) throw std::runtime_error(runs_dir_.string() + ": cannot create the run directory: " + ec.message());
}

std::string RunStore::create_run() {
  const std::string base = utc_format("%Y%m%dT%H%M%SZ");
  for (int n = 1; n < 1000; ++n) {
    const std::string id = n == 1 ? base : base + "-" + std::to_string(n);
    std::error_code ec;
    if (fs::create_directory(runs_dir_ / id, ec)) return id;
    if (ec) throw std::runtime_error((runs_dir_ / id).string() + ": cannot create: " + ec.message());
  }
  throw std::runtime_error("cannot find a free run id under " + runs_dir_.string());
}

std::vector<std::string> RunStore::recover_interrupted() {
  std::vector<std::string> ids;
  for (const auto& record : list()) {
    if (record.state != RunState::running) continue;
    RunRecord r = record;
    r.state = RunState::interrupted;
    r.reason = "handeyed stopped while the run was going (crash or power loss); the dataset holds the poses "
               "recorded until then";
    r.finished_utc = utc_now_iso8601();
    RunFiles files(*this, r.id);
    files.write_record(r);
    ids.push_back(r.id);
  }
  return ids;
}

std::vector<RunRecord> RunStore::list() const {
  std::vector<RunRecord> records;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(runs_dir_, ec)) {
    if (!entry.is_directory() || !valid_run_id(entry.path().filename().string())) continue;
    if (auto r = load(entry.path().filename().string())) records.push_back(std::move(*r));
  }
  std::sort(records.begin(), records.end(), [](const RunRecord& a, const RunRecord& b) { return a.id > b.id; });
  return records;
}

std::optional<RunRecord> RunStore::load(const std::string& id) const {
  if (!valid_run_id(id)) return std::nullopt;
  const auto j = read_json_file(run_dir(id) / "run.json");
  if (!j) return std::nullopt;
  try {
    return run_record_from_json(*j);
  } catch (const std::exception& e) {
    spdlog::warn("run {}: {}", id, e.what());
    return std::nullopt;
  }
}

std::optional<json> RunStore::load_result(const std::string& id) const {
  if (!valid_run_id(id)) return std::nullopt;
  return read_json_file(run_dir(id) / "result.json");
}

std::optional<RunRecord> RunStore::latest_succeeded(RunKind kind) const {
  for (auto& r : list()) {
    if (r.kind == kind && r.state == RunState::succeeded) return r;
  }
  return std::nullopt;
}

RunFiles::RunFiles(const RunStore& store, std::string id) : id_(std::move(id)), dir_(store.run_dir(id_)) {
  // Opened once; a failure here is reported by log() (the run goes on without its log file).
  log_fd_ = ::open((dir_ / "run.log").c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
}

RunFiles::~RunFiles() {
  if (log_fd_ >= 0) ::close(log_fd_);
}

void RunFiles::write_record(const RunRecord& record) { write_file_atomically(dir_ / "run.json", to_json(record).dump(2) + "\n"); }

void RunFiles::write_dataset(const json& dataset) {
  write_file_atomically(dir_ / "dataset.json", dataset.dump(1) + "\n");
}

void RunFiles::write_result(const json& result) { write_file_atomically(dir_ / "result.json", result.dump(2) + "\n"); }

void RunFiles::write_plan(const json& plan) { write_file_atomically(dir_ / "plan.json", plan.dump(2) + "\n"); }

void RunFiles::log(const std::string& level, const std::string& message) {
  if (log_fd_ < 0) throw std::runtime_error((dir_ / "run.log").string() + ": cannot open for appending");
  const std::string line = utc_now_iso8601() + " " + level + " " + message + "\n";
  // One write(2) per line with O_APPEND: a line is never interleaved or torn by another writer.
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(log_fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw std::runtime_error((dir_ / "run.log").string() + ": cannot append: " + std::strerror(errno));
    done += static_cast<std::size_t>(n);
  }
}

void RunFiles::sync_log() {
  if (log_fd_ >= 0 && ::fdatasync(log_fd_) != 0) {
    throw std::runtime_error((dir_ / "run.log").string() + ": cannot sync: " + std::strerror(errno));
  }
}

}  // namespace handeye
