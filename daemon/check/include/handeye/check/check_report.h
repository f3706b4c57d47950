#pragma once
// The result of a commissioning check: one line per step of a fixed sequence, each with its
// verdict, what was found and, for a failure or a warning, what to change. A step that cannot run
// because an earlier one failed is skipped, so the first failure is the one to fix.
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace handeye::check {

enum class Verdict { pass, warn, fail, skipped };

// The first step of every check, the sensor's and the robot's: did the device answer at all.
constexpr const char* kReachable = "reachable";
const char* to_string(Verdict verdict);

struct CheckLine {
  std::string name;  // "reachable", "job configuration", ...
  Verdict verdict = Verdict::skipped;
  std::string found;   // what was measured or read
  std::string change;  // what to change (failures and warnings)
};

struct CheckReport {
  std::string device;  // "sensor 192.168.1.10", "robot 192.168.125.1:1025"
  std::vector<CheckLine> lines;
  // No line failed (warnings and skipped lines after a pass do not fail the check).
  bool passed() const;
  void pass(std::string name, std::string found);
  void warn(std::string name, std::string found, std::string change);
  void fail(std::string name, std::string found, std::string change);
  void skip(std::string name, std::string why);
  // The steps a failure leaves unrun, each with the same reason.
  template <class Names>
  void skip_all(const Names& names, const std::string& why) {
    for (const char* name : names) skip(name, why);
  }
  const CheckLine* find(const std::string& name) const;
  CheckLine* find(const std::string& name);
};

// A fixed-width table: "PASS  reachable          answered ..." with the change on its own
// indented line below a failure or warning, and a last line with the overall verdict.
std::string format_table(const CheckReport& report);
// {"device", "passed", "lines": [{"name", "verdict", "found", "change"}]}
nlohmann::json to_json(const CheckReport& report);

}  // namespace handeye::check
