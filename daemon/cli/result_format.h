#pragma once
// --format, --frame, --tool-name and --child-frame of `handeye solve` and `handeye result`: one set
// of options, printed through handeye/records/transform_formats.h.
#include "handeye/records/transform_formats.h"

#include <CLI/CLI.hpp>

#include <Eigen/Geometry>

#include <string>

namespace handeye::cli {

struct FormatArgs {
  std::string format = "json";
  std::string frame = "sensor";
  std::string tool_name = "tGocator";
  std::string child_frame = "gocator";

  TransformFormat transform_format() const { return *parse_transform_format(format); }
  ToolText tool_text(const Eigen::Isometry3d& flange_sensor, const ToolLoad& load) const;
};

// Registers the options on `cmd`; returns the --format option (for --human to exclude it).
CLI::Option* add_format_options(CLI::App* cmd, FormatArgs& args, const std::string& default_format);

// The text of the rapid, ros, urdf or matrix format (not json or human: each command prints those).
std::string pasteable_text(const FormatArgs& args, const Eigen::Isometry3d& flange_sensor, const ToolLoad& load);

// Usage check after parsing: --frame beam with --format json is refused (the JSON result is always
// in the sensor frame). Empty when fine, else the message.
std::string format_usage_error(const FormatArgs& args);

}  // namespace handeye::cli
