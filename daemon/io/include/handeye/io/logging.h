#pragma once
// Logging to stderr for both binaries. Under systemd (JOURNAL_STREAM set) each line starts with
// the syslog level prefix journald understands ("<3>") and carries no timestamp, since journald
// stamps lines itself; on a terminal lines are timestamped for people.
#include "handeye/common/escaped_exception.h"

#include <spdlog/common.h>
#include <spdlog/formatter.h>

#include <exception>
#include <memory>
#include <optional>
#include <string>

namespace handeye::logging {

enum class Format { human, journal };

// journal when JOURNAL_STREAM is set in the environment, human otherwise.
Format format_from_environment();

std::unique_ptr<spdlog::formatter> make_formatter(Format format);

// Parses "trace|debug|info|warn|error|critical|off"; nullopt for anything else.
std::optional<spdlog::level::level_enum> parse_level(const std::string& name);

// Installs a stderr logger as spdlog's default with the given format and level.
void setup(spdlog::level::level_enum level, Format format = format_from_environment());

// The completion handler of background coroutines lives with the drivers (common/escaped_exception.h).
using handeye::log_escaped_exception;

}  // namespace handeye::logging
