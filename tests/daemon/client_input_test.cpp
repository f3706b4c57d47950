// What a client can make handeyed read, and what a client's input costs the event loop: plans
// named by a client come only from calibration.plan_dir under one refusal message, errors echo
// no bytes of a file, a refused start leaves no run directory, and a big capture does not stall
// the other clients. Against the simulated cell.
#include "sim_service_fixture.h"
#include "support/command_runner.h"

#include "handeye/common/bounded_file.h"
#include "handeye/run/run_store.h"

#include <gmock/gmock.h>
#include <sys/stat.h>

#include <sys/wait.h>

#include <cstdio>
#include <fstream>

namespace handeye {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

struct Refusal {
  int code = 0;
  std::string message;
  json data;
};

Refusal refusal_of(rpc::Client& c, const std::string& method, const json& params) {
  try {
    c.call(method, params);
  } catch (const rpc::CallError& e) {
    return {e.code(), e.what(), e.data()};
  }
  return {};
}

// The handeye CLI with `args`, as a user runs it; stderr is in `out`.
handeye::testing::CommandResult handeye_cli(const std::string& args) {
  return handeye::testing::run_command(std::string(HANDEYE_BINARY_DIR) + "/bin/handeye " + args,
                                       handeye::testing::Stderr::merged);
}

std::size_t entries_in(const fs::path& d) {
  if (!fs::exists(d)) return 0;
  return static_cast<std::size_t>(std::distance(fs::directory_iterator(d), fs::directory_iterator()));
}

class ClientInput : public testing::SimServiceTest {
 protected:
  void SetUp() override {
    SimServiceTest::SetUp();
    plans = dir / "plans";
    fs::create_directories(plans);
    config.calibration.plan_dir = plans.string();
    config.calibration.pose_count = 8;
    config.calibration.coarse_pose_count = 6;
    config.calibration.min_good_poses = 6;
  }
  fs::path plans;
};

TEST_F(ClientInput, APlanIsNamedOnlyInsidePlanDirAndEveryOtherNameGetsTheSameRefusal) {
  start();
  rpc::Client c(config.daemon.socket_path);
  const json generated = c.call("calibration.plan");
  // The plan comes with its prediction: a 1-sigma per axis of X, the usable poses, the cell time.
  ASSERT_TRUE(generated.contains("prediction")) << generated.dump();
  EXPECT_TRUE(generated["prediction"]["determined"].get<bool>());
  EXPECT_EQ(generated["prediction"]["position_std_mm"].size(), 3u);
  EXPECT_EQ(generated["prediction"]["usable_poses"], generated["count"]);
  EXPECT_GT(generated["prediction"]["cell_time_s"]["total"].get<double>(), 0.0);
  EXPECT_THAT(generated["prediction"]["noise"]["source"].get<std::string>(), ::testing::HasSubstr("configured"));
  std::ofstream(plans / "good.json") << json{{"poses", generated["poses"]}}.dump(1);
  // Secret-looking files next to and inside plan_dir: none of their bytes may come back.
  std::ofstream(dir / "secret.json") << R"({"poses": [], "SECRET_KEY_NAME": 1})";
  std::ofstream(plans / "syntax.json") << "{\n  \"poses\": SECRET_BYTES\n}";
  std::ofstream(plans / "big.json") << std::string(kMaxPlanBytes + 1, ' ');
  ASSERT_EQ(::mkfifo((plans / "fifo.json").c_str(), 0600), 0);
  fs::create_directories(plans / "sub");
  fs::create_symlink(dir / "secret.json", plans / "out.json");
  fs::create_symlink("/dev/zero", plans / "zero.json");
  fs::create_symlink("good.json", plans / "alias.json");

  // Inside plan_dir, by a plain name (or a symlink to one inside it): the plan.
  const json named = c.call("calibration.plan", {{"plan_name", "good.json"}});
  EXPECT_EQ(named["count"], generated["count"]);
  EXPECT_THAT(named["source"].get<std::string>(), HasSubstr("good.json"));
  EXPECT_EQ(c.call("calibration.plan", {{"plan_name", "alias.json"}})["count"], generated["count"]);

  // Everything else: one message, whatever is (or is not) behind the name. The FIFO and the
  // symlink to /dev/zero get their reply at once: this call would hang (or grow without end)
  // if either were opened for reading.
  const Refusal first = refusal_of(c, "calibration.plan", {{"plan_name", "missing.json"}});
  EXPECT_EQ(first.code, -32602);
  EXPECT_EQ(first.data["field"], "params.plan_name");
  EXPECT_THAT(first.message, HasSubstr("calibration.plan_dir"));
  for (const std::string& name :
       std::vector<std::string>{"../secret.json", (dir / "secret.json").string(), "/etc/passwd", "out.json",
                                "zero.json", "fifo.json", "sub", "big.json", "..", ".", "", "sub/../good.json"}) {
    const Refusal r = refusal_of(c, "calibration.plan", {{"plan_name", name}});
    EXPECT_EQ(r.code, -32602) << name;
    EXPECT_EQ(r.message, first.message) << name;
    EXPECT_EQ(r.data["field"], "params.plan_name") << name;
  }
  // calibration.start takes the same rule.
  EXPECT_EQ(refusal_of(c, "calibration.start", {{"plan_name", "fifo.json"}}).message, first.message);
  EXPECT_EQ(entries_in(fs::path(config.daemon.state_dir) / "runs"), 0u);

  // A plan that is not JSON: line and column, not the bytes.
  const Refusal syntax = refusal_of(c, "calibration.plan", {{"plan_name", "syntax.json"}});
  EXPECT_EQ(syntax.data["field"], "params.plan_name");
  EXPECT_THAT(syntax.message, HasSubstr("not valid JSON at line 2, column 12"));
  EXPECT_THAT(syntax.message, Not(HasSubstr("SECRET")));

  // A path is never opened: plan_file is refused without a look at it, the same for any path.
  const Refusal shadow = refusal_of(c, "calibration.plan", {{"plan_file", "/etc/shadow"}});
  EXPECT_EQ(shadow.data["field"], "params.plan_file");
  EXPECT_EQ(refusal_of(c, "calibration.plan", {{"plan_file", (dir / "secret.json").string()}}).message, shadow.message);
  EXPECT_EQ(refusal_of(c, "calibration.start", {{"plan_file", "/dev/zero"}}).message, shadow.message);
  EXPECT_THAT(
      refusal_of(c, "calibration.plan", {{"plan_name", "good.json"}, {"plan", json{{"poses", generated["poses"]}}}})
          .message,
      HasSubstr("not both"));
}

TEST_F(ClientInput, TheCliSendsItsPlanFileInlineOrNamesAPlanOfPlanDir) {
  start();
  rpc::Client c(config.daemon.socket_path);
  const json generated = c.call("calibration.plan");
  const json plan = {{"poses", generated["poses"]}};
  // The user's own file, readable by the user only: the CLI reads it, the daemon never opens it.
  const fs::path mine = dir / "mine.json";
  std::ofstream(mine) << plan.dump(1);
  fs::permissions(mine, fs::perms::owner_read | fs::perms::owner_write);
  std::ofstream(plans / "good.json") << plan.dump(1);
  const std::string socket = "--socket " + config.daemon.socket_path;
  auto run_and_cancel = [&](const std::string& args) {
    const auto cmd = handeye_cli("calibrate " + socket + " --no-wait " + args);
    EXPECT_EQ(cmd.exit_code, 0) << cmd.out;
    std::string id = cmd.out.substr(0, cmd.out.find('\n'));
    const json result = c.call("calibration.result", {{"run", id}});
    refusal_of(c, "calibration.cancel", nullptr);  // a run that already ended refuses: either is fine here
    EXPECT_TRUE(wait_status(c, [](const json& s) { return held_by(s).empty(); }));
    return result["run"]["plan_source"].get<std::string>();
  };
  EXPECT_EQ(run_and_cancel("--plan " + mine.string()), "inline plan");
  EXPECT_THAT(run_and_cancel("--plan-name good.json"), HasSubstr("good.json"));

  // The CLI refuses what is not a regular file at once, naming the option and the rule.
  const auto zero = handeye_cli("calibrate " + socket + " --no-wait --plan /dev/zero");
  EXPECT_EQ(zero.exit_code, 2) << zero.out;
  EXPECT_THAT(zero.out, HasSubstr("--plan: /dev/zero: the plan file is not a regular file"));
  std::ofstream(dir / "broken.json") << "{\"poses\": [\n  }";
  const auto broken = handeye_cli("calibrate " + socket + " --no-wait --plan " + (dir / "broken.json").string());
  EXPECT_EQ(broken.exit_code, 2) << broken.out;
  EXPECT_THAT(broken.out, HasSubstr("not valid JSON at line 2, column 3"));
}

TEST_F(ClientInput, TheCliSaysThereAreNoRunsAndStatusFailsOnADeviceInFault) {
  start_cell();
  // A module of another protocol version: the robot client ends in fault and, with this backoff,
  // stays there while the CLI looks.
  on_loop([&] {
    mock::MockAbbFaults faults;
    faults.other_version = true;
    cell->robot().set_faults(faults);
    return 0;
  });
  config.robot.reconnect = {60000, 60000};
  start_service();
  rpc::Client c(config.daemon.socket_path);
  const std::string socket = " --socket " + config.daemon.socket_path;
  const auto runs = handeye_cli("runs" + socket);
  EXPECT_EQ(runs.exit_code, 0) << runs.out;
  EXPECT_THAT(runs.out, HasSubstr("no runs stored yet"));
  ASSERT_TRUE(wait_status(c, [](const json& s) { return s["robot"]["state"] == "fault"; }));
  const auto status = handeye_cli("status" + socket);
  EXPECT_EQ(status.exit_code, 1) << status.out;
  EXPECT_THAT(status.out, HasSubstr("handeye status: the robot is in fault"));
}

TEST_F(ClientInput, WithoutPlanDirNoNameIsTaken) {
  config.calibration.plan_dir.clear();
  start();
  rpc::Client c(config.daemon.socket_path);
  const Refusal r = refusal_of(c, "calibration.plan", {{"plan_name", "good.json"}});
  EXPECT_EQ(r.data["field"], "params.plan_name");
  EXPECT_THAT(r.message, HasSubstr("no calibration.plan_dir is configured"));
}

TEST_F(ClientInput, AStartOrVerifyRefusedAsBusyLeavesNoRunDirectory) {
  // A succeeded calibration to verify against, as a finished run leaves it.
  const fs::path runs = fs::path(config.daemon.state_dir) / "runs";
  const fs::path old_run = runs / "20200101T000000Z";
  fs::create_directories(old_run);
  RunRecord record;
  record.id = old_run.filename().string();
  record.state = RunState::succeeded;
  record.started_utc = record.finished_utc = "2020-01-01T00:00:00Z";
  std::ofstream(old_run / "run.json") << to_json(record).dump();
  std::ofstream(old_run / "result.json") << json{
      {"hand_eye",
       {{"position_mm", config.calibration.nominal_hand_eye.position_mm},
        {"quaternion", config.calibration.nominal_hand_eye.quaternion}}},
      {"sphere_center_base_mm", config.calibration.sphere_center_base_mm},
      {"sphere_radius_mm",
       config.calibration.sphere_radius_mm}}.dump();
  start();
  rpc::Client c(config.daemon.socket_path);
  rpc::Client capturing(config.daemon.socket_path, 60s);
  capturing.send_line(R"({"jsonrpc":"2.0","id":1,"method":"sensor.capture","params":{"count":100,"points":false}})");
  ASSERT_TRUE(wait_status(c, [](const json& s) { return held_by(s).find("sensor.capture") != std::string::npos; }));
  const Refusal start_refused = refusal_of(c, "calibration.start", json::object());
  EXPECT_EQ(start_refused.code, -32000);
  EXPECT_THAT(start_refused.message, HasSubstr("calibration.start refused: a sensor.capture"));
  const Refusal verify_refused = refusal_of(c, "calibration.verify", json::object());
  EXPECT_EQ(verify_refused.code, -32000);
  EXPECT_THAT(verify_refused.message, HasSubstr("calibration.verify refused: a sensor.capture"));
  EXPECT_EQ(entries_in(runs), 1u) << "a refused start or verify left a run directory";
  const json reply = reply_of(capturing);
  EXPECT_TRUE(reply.contains("result")) << reply.dump();
  EXPECT_TRUE(wait_status(c, [](const json& s) { return held_by(s).empty(); }));
}

TEST_F(ClientInput, StatusIsAnsweredWhileTheLargestCaptureIsDescribed) {
  start();
  rpc::Client c(config.daemon.socket_path);
  // Beyond the cap, refused naming the field and the cap.
  const Refusal too_many = refusal_of(c, "sensor.capture", {{"count", 26}});
  EXPECT_EQ(too_many.data["field"], "params.count");
  EXPECT_THAT(too_many.message, HasSubstr("at most 25 profiles with points"));

  // The largest capture with points; another client asks for status all the while. Each status
  // reply is an event of its own: the replies must keep coming while the capture is described
  // and serialised (the old code fitted and built 1000 profiles on the loop: 2.7 s of silence).
  rpc::Client capturing(config.daemon.socket_path, 60s);
  capturing.send_line(R"({"jsonrpc":"2.0","id":1,"method":"sensor.capture","params":{"count":25}})");
  ASSERT_TRUE(wait_status(c, [](const json& s) { return held_by(s).find("sensor.capture") != std::string::npos; }));
  std::optional<json> reply;
  int answered = 0;
  auto slowest = std::chrono::steady_clock::duration::zero();
  while (!reply) {
    const auto asked = std::chrono::steady_clock::now();
    c.call("status");
    slowest = std::max(slowest, std::chrono::steady_clock::now() - asked);
    ++answered;
    if (auto m = capturing.next_message(0ms); m && m->contains("id")) reply = *m;
  }
  ASSERT_TRUE(reply->contains("result")) << reply->dump().substr(0, 300);
  EXPECT_EQ((*reply)["result"]["profiles"].size(), 25u);
  EXPECT_FALSE((*reply)["result"]["profiles"][0]["points_mm"].empty());
  const auto slowest_ms = std::chrono::duration_cast<std::chrono::milliseconds>(slowest).count();
  RecordProperty("slowest_status_ms", static_cast<int>(slowest_ms));
  RecordProperty("status_replies", answered);
  std::printf("status during a capture of 25 profiles with points: %d replies, slowest %lld ms\n", answered,
              static_cast<long long>(slowest_ms));
  EXPECT_GT(answered, 1);
  EXPECT_LT(slowest_ms, 1000) << "a status call waited behind the capture";
}

}  // namespace
}  // namespace handeye
