#pragma once
// How a `handeye` subcommand plugs into the command line: each subcommand file defines one
// add_*_command function that registers its options on the root app and, when the subcommand is
// chosen, stores its runner in `selected`. main() parses, then runs the runner it got.
#include "suggest.h"

#include <CLI/CLI.hpp>

#include <cmath>
#include <exception>
#include <functional>
#include <iostream>
#include <string>

namespace handeye::cli {

// Exit codes shared by every subcommand.
enum ExitCode : int {
  kOk = 0,
  kFailed = 1,        // the job could not be done (device refused, degenerate data, failed run)
  kUsage = 2,         // bad command line or unreadable input
  kNoDaemon = 3,      // handeyed is not reachable on its socket
  kNoPermission = 4,  // the socket is there but not ours: not in its group (handeye)
};

using Runner = std::function<int()>;

// "MM,DEG", both finite and >= 0.
inline bool parse_mm_deg(const std::string& text, double& out_mm, double& out_deg) {
  const auto comma = text.find(',');
  if (comma == std::string::npos) return false;
  try {
    std::size_t used = 0;
    const std::string a = text.substr(0, comma), b = text.substr(comma + 1);
    const double mm = std::stod(a, &used);
    if (used != a.size()) return false;
    const double deg = std::stod(b, &used);
    if (used != b.size()) return false;
    if (!std::isfinite(mm) || !std::isfinite(deg) || mm < 0 || deg < 0) return false;
    out_mm = mm;
    out_deg = deg;
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

void add_solve_command(CLI::App& root, Runner& selected);
void add_profile_command(CLI::App& root, Runner& selected);
void add_robot_command(CLI::App& root, Runner& selected);
void add_daemon_commands(CLI::App& root, Runner& selected);  // status, calibrate, cancel, ...
void add_sim_command(CLI::App& root, Runner& selected);
void add_report_command(CLI::App& root, Runner& selected);
void add_plan_command(CLI::App& root, Runner& selected);
// `sensor check` and `robot check`; after add_robot_command (it adds to `robot`).
void add_check_commands(CLI::App& root, Runner& selected);

// Parses the command line (usage errors: exit 2), calls after_parse (logging set-up), then runs
// the chosen subcommand; an exception it lets through is a failure (exit 1) with its message.
inline int parse_and_run(CLI::App& app, const Runner& selected, int argc, char** argv,
                         const std::function<void()>& after_parse = {}) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    if (e.get_exit_code() == 0) return code;
    if (const std::string hint = suggestion(app, argc, argv); !hint.empty()) std::cerr << "handeye: " << hint << "\n";
    return kUsage;
  }
  if (after_parse) after_parse();
  if (!selected) {
    std::cerr << "handeye: no subcommand chosen\n";
    return kUsage;
  }
  try {
    return selected();
  } catch (const std::exception& e) {
    std::cerr << "handeye: " << e.what() << "\n";
    return kFailed;
  }
}

}  // namespace handeye::cli
