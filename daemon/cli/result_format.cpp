#include "result_format.h"

#include "handeye/common/errors.h"

#include <stdexcept>

namespace handeye::cli {

ToolText FormatArgs::tool_text(const Eigen::Isometry3d& flange_sensor, const ToolLoad& load) const {
  ToolText t;
  t.flange_sensor = flange_sensor;
  t.frame = *parse_tool_frame(frame);
  t.tool_name = tool_name;
  t.child_frame = child_frame;
  t.load = load;
  return t;
}

CLI::Option* add_format_options(CLI::App* cmd, FormatArgs& args, const std::string& default_format) {
  args.format = default_format;
  auto* format =
      cmd->add_option("--format", args.format,
                      "json, human, rapid (a RAPID module with a PERS tooldata), ros (static_transform_publisher "
                      "and tf2 YAML), urdf (<origin>) or matrix (4x4, mm)")
          ->check(CLI::IsMember({"json", "human", "rapid", "ros", "urdf", "matrix"}))
          ->capture_default_str();
  cmd->add_option("--frame", args.frame,
                  "the tool frame: sensor (z the range axis, back at the flange) or beam (z along the laser, away "
                  "from the sensor: sensor turned 180 deg about x)")
      ->check(CLI::IsMember({"sensor", "beam"}))
      ->capture_default_str();
  cmd->add_option("--tool-name", args.tool_name, "the RAPID tooldata's name (a letter, then letters, digits, _; <= 32)")
      ->check([](const std::string& name) {
        try {
          check_rapid_name(name);
          return std::string();
        } catch (const InputError& e) {
          return std::string(e.what());
        }
      })
      ->capture_default_str();
  cmd->add_option("--child-frame", args.child_frame, "the tool's frame name in the ros and urdf formats")
      ->check([](const std::string& name) {
        try {
          check_frame_name(name);
          return std::string();
        } catch (const InputError& e) {
          return std::string(e.what());
        }
      })
      ->capture_default_str();
  return format;
}

std::string pasteable_text(const FormatArgs& args, const Eigen::Isometry3d& flange_sensor, const ToolLoad& load) {
  const ToolText tool = args.tool_text(flange_sensor, load);
  switch (args.transform_format()) {
    case TransformFormat::rapid:
      return rapid_module_text(tool);
    case TransformFormat::ros:
      return ros_text(tool);
    case TransformFormat::urdf:
      return urdf_text(tool);
    case TransformFormat::matrix:
      return matrix_text(tool);
    case TransformFormat::json:
    case TransformFormat::human:
      break;
  }
  throw std::logic_error("pasteable_text: json and human are printed by the command");
}

std::string format_usage_error(const FormatArgs& args) {
  if (args.transform_format() == TransformFormat::json && args.frame != "sensor") {
    return "--frame " + args.frame +
           ": the JSON result is always in the sensor frame (its frame_note); use --format "
           "human, rapid, ros, urdf or matrix";
  }
  return {};
}

}  // namespace handeye::cli
