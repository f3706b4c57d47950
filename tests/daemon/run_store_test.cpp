// The run store's own rules, on a temporary state dir: the accepted run is kept over restarts,
// and pruning deletes the oldest runs beyond keep_runs but never the accepted one or a running one.
#include "handeye/run/run_store.h"
#include "handeye/run/calibration_run.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

namespace handeye {
namespace {

namespace fs = std::filesystem;

class RunStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() / ("handeye-run-store-" + std::to_string(::getpid()) + "-" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
  }
  void TearDown() override { fs::remove_all(dir); }

  // A run directory with its run.json; ids sort by age (oldest first as given).
  static void add_run(RunStore& store, const std::string& id, RunState state) {
    fs::create_directories(store.run_dir(id));
    RunRecord r;
    r.id = id;
    r.state = state;
    r.started_utc = "2026-12-16T00:00:00Z";
    write_file_atomically(store.run_dir(id) / "run.json", to_json(r).dump());
  }
  static std::vector<std::string> ids(const RunStore& store) {
    std::vector<std::string> out;
    for (const auto& r : store.list()) out.push_back(r.id);
    return out;
  }

  fs::path dir;
};

TEST_F(RunStoreTest, PruneKeepsTheNewestTheAcceptedAndTheRunning) {
  RunStore store(dir);
  add_run(store, "20261201T000000Z", RunState::succeeded);  // accepted, the oldest
  add_run(store, "20261202T000000Z", RunState::failed);
  add_run(store, "20261203T000000Z", RunState::running);  // still going (or left so)
  add_run(store, "20261204T000000Z", RunState::succeeded);
  add_run(store, "20261205T000000Z", RunState::cancelled);
  add_run(store, "20261206T000000Z", RunState::succeeded);
  store.write_accepted({"20261201T000000Z", "2026-12-16T00:00:00Z", "pid 1 uid 0"});
  const auto removed = store.prune(2);
  EXPECT_EQ(removed, (std::vector<std::string>{"20261204T000000Z", "20261202T000000Z"}));
  EXPECT_EQ(ids(store),
            (std::vector<std::string>{"20261206T000000Z", "20261205T000000Z", "20261203T000000Z", "20261201T000000Z"}));
  EXPECT_FALSE(fs::exists(store.run_dir("20261202T000000Z")));
  EXPECT_TRUE(store.prune(2).empty()) << "a second prune finds nothing more";
}

TEST_F(RunStoreTest, TheAcceptedRunIsReadBackAndABadFileReadsAsNone) {
  {
    RunStore store(dir);
    EXPECT_FALSE(store.accepted());
    store.write_accepted({"20261201T000000Z", "2026-12-16T10:00:00Z", "pid 7 uid 1000 (operator)"});
  }
  RunStore again(dir);  // the next daemon
  const auto a = again.accepted();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->run_id, "20261201T000000Z");
  EXPECT_EQ(a->by, "pid 7 uid 1000 (operator)");
  write_file_atomically(dir / "accepted.json", R"({"run": "../../etc"})");
  EXPECT_FALSE(again.accepted()) << "a run id that is not one must not name a directory";
}

// What verify and apply read of a stored result: X, the sphere and the claimed 1-sigma; a claim
// that is not a number is named, not reported as a missing X.
TEST(StoredCalibration, ReadsXTheSphereAndTheClaimAndNamesABadClaim) {
  nlohmann::json result = {
      {"hand_eye", {{"position_mm", {1.0, -2.0, 370.0}}, {"quaternion", {0.0, 1.0, 0.0, 0.0}}}},
      {"sphere_center_base_mm", {340.0, 0.0, 60.0}},
      {"sphere_radius_mm", 12.7},
      {"uncertainty", {{"position_std_mm", {0.01, 0.03, 0.02}}, {"rotation_std_deg", {0.02, 0.01, 0.05}}}}};
  const auto stored = stored_calibration_from_result("R1", result);
  EXPECT_NEAR(stored.hand_eye.translation().z(), 370.0, 1e-12);
  EXPECT_DOUBLE_EQ(stored.position_std_mm, 0.03);
  EXPECT_DOUBLE_EQ(stored.rotation_std_deg, 0.05);
  result["uncertainty"]["rotation_std_deg"][1] = "n/a";
  try {
    stored_calibration_from_result("R1", result);
    ADD_FAILURE() << "a claim that is not a number was read";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("uncertainty.rotation_std_deg holds \"n/a\""));
    EXPECT_THAT(e.what(), ::testing::Not(::testing::HasSubstr("no usable hand_eye")));
  }
}

}  // namespace
}  // namespace handeye
