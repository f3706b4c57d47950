// handeye: the command-line tool. Offline work (solve), direct device access (profile, robot),
// the simulated cell (sim) and the client of handeyed (status, calibrate, ...).
#include "command.h"
#include "handeye/io/logging.h"

#include <exception>
#include <iostream>
#include <string>

// Everything, the logger's set-up included, runs inside the try: an exception escaping main would
// end in std::terminate (an abort without a message) instead of an exit code and the error.
int main(int argc, char** argv) {
  try {
    CLI::App app{"handeye: hand-eye calibration of a line-laser sensor on a robot", "handeye"};
    app.require_subcommand(1);
    app.footer(
        "Exit codes: 0 success, 1 failed or refused (a failed run, a refused solve, a device in fault for\n"
        "status), 2 usage or unreadable input, 3 no daemon on the socket, 4 permission denied on the socket\n"
        "(not a member of the group handeye).");
    app.set_version_flag("--version", std::string("handeye ") + HANDEYE_VERSION);
    std::string log_level = "warn";
    app.add_option("--log-level", log_level, "trace, debug, info, warn, error, critical or off")
        ->check(CLI::IsMember({"trace", "debug", "info", "warn", "warning", "error", "critical", "off"}));

    handeye::cli::Runner selected;
    handeye::cli::add_solve_command(app, selected);
    handeye::cli::add_profile_command(app, selected);
    handeye::cli::add_robot_command(app, selected);
    handeye::cli::add_check_commands(app, selected);
    handeye::cli::add_daemon_commands(app, selected);
    handeye::cli::add_sim_command(app, selected);
    handeye::cli::add_report_command(app, selected);
    handeye::cli::add_plan_command(app, selected);

    return handeye::cli::parse_and_run(app, selected, argc, argv,
                                       [&] { handeye::logging::setup(*handeye::logging::parse_level(log_level)); });
  } catch (const std::exception& e) {
    std::cerr << "handeye: " << e.what() << "\n";
  } catch (...) {
    std::cerr << "handeye: an unknown exception\n";
  }
  return handeye::cli::kFailed;
}
