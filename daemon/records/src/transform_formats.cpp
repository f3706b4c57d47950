#include "handeye/records/transform_formats.h"

#include "handeye/calib/abb_pose.h"
#include "handeye/common/angles.h"
#include "handeye/common/errors.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>

namespace handeye {
namespace {

// Digits: mm to the micrometre, metres to the nanometre, rotations to 1e-9 (far below the
// solver's 1-sigma, so that a pasted value does not add to it).
constexpr int kMetreDecimals = 9;
constexpr int kRadianDecimals = 9;
constexpr int kQuaternionDecimals = 9;

const ToolLoad& effective_load(const ToolLoad& load) {
  return load.set() ? load : kPlaceholderLoad;
}

const char* frame_description(ToolFrame frame) {
  return frame == ToolFrame::beam ? "beam frame: z along the laser, away from the sensor"
                                  : "sensor frame: z the range axis, pointing back at the flange";
}

}  // namespace

std::optional<TransformFormat> parse_transform_format(std::string_view name) {
  if (name == "json") return TransformFormat::json;
  if (name == "human") return TransformFormat::human;
  if (name == "rapid") return TransformFormat::rapid;
  if (name == "ros") return TransformFormat::ros;
  if (name == "urdf") return TransformFormat::urdf;
  if (name == "matrix") return TransformFormat::matrix;
  return std::nullopt;
}

std::optional<ToolFrame> parse_tool_frame(std::string_view name) {
  if (name == "sensor") return ToolFrame::sensor;
  if (name == "beam") return ToolFrame::beam;
  return std::nullopt;
}

const char* to_string(ToolFrame frame) {
  return frame == ToolFrame::beam ? "beam" : "sensor";
}

Eigen::Matrix3d sensor_from_tool(ToolFrame frame) {
  if (frame == ToolFrame::sensor) return Eigen::Matrix3d::Identity();
  return Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
}

Eigen::Isometry3d flange_from_tool(const Eigen::Isometry3d& flange_sensor, ToolFrame frame) {
  Eigen::Isometry3d sensor_tool = Eigen::Isometry3d::Identity();
  sensor_tool.linear() = sensor_from_tool(frame);
  return flange_sensor * sensor_tool;
}

EulerZyx euler_zyx(const Eigen::Matrix3d& r) {
  EulerZyx e;
  const double cos_y = std::hypot(r(0, 0), r(1, 0));
  e.y = std::atan2(-r(2, 0), cos_y);
  if (cos_y > 1e-12) {
    e.x = std::atan2(r(2, 1), r(2, 2));
    e.z = std::atan2(r(1, 0), r(0, 0));
  } else {
    // Gimbal lock: R = Rz(z) Ry(+-90) Rx(x) depends on z -+ x only; x = 0 carries it all in z.
    e.x = 0.0;
    e.z = std::atan2(-r(0, 1), r(1, 1));
  }
  return e;
}

Eigen::Matrix3d rotation_from_euler_zyx(const EulerZyx& e) {
  return (Eigen::AngleAxisd(e.z, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(e.y, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(e.x, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

namespace {

// RAPID's reserved words (the kernel's list), and the system's own data a module must not
// declare again. RAPID names ignore case.
constexpr std::string_view kRapidReserved[] = {
    "ALIAS",   "AND",      "BACKWARD", "CASE",     "CONNECT", "CONST",     "DEFAULT",     "DIV",          "DO",
    "ELSE",    "ELSEIF",   "ENDFOR",   "ENDFUNC",  "ENDIF",   "ENDMODULE", "ENDPROC",     "ENDRECORD",    "ENDTEST",
    "ENDTRAP", "ENDWHILE", "ERROR",    "EXIT",     "FALSE",   "FOR",       "FROM",        "FUNC",         "GOTO",
    "IF",      "INOUT",    "LOCAL",    "MOD",      "MODULE",  "NOSTEPIN",  "NOT",         "NOVIEW",       "OR",
    "PERS",    "PROC",     "RAISE",    "READONLY", "RECORD",  "RETRY",     "RETURN",      "STEP",         "SYSMODULE",
    "TEST",    "THEN",     "TO",       "TRAP",     "TRUE",    "TRYNEXT",   "UNDO",        "VAR",          "VIEWONLY",
    "WHILE",   "WITH",     "XOR",      "TOOL0",    "WOBJ0",   "LOAD0",     "HANDEYETOOL", "HANDEYESERVER"};

bool same_ignoring_case(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::toupper(static_cast<unsigned char>(x)) == std::toupper(static_cast<unsigned char>(y));
         });
}

}  // namespace

void check_rapid_name(std::string_view name, std::string_view what) {
  const auto fail = [&](const std::string& rule) {
    throw InputError(fmt::format("{} \"{}\" is not a RAPID name: {}", what, name, rule));
  };
  if (name.empty()) fail("it is empty");
  if (name.size() > 32) fail(fmt::format("{} characters, at most 32", name.size()));
  if (std::isalpha(static_cast<unsigned char>(name[0])) == 0) fail("the first character must be a letter");
  for (const char c : name) {
    if (std::isalnum(static_cast<unsigned char>(c)) == 0 && c != '_') {
      fail(fmt::format("'{}' is not a letter, digit or '_'", c));
    }
  }
  for (const std::string_view word : kRapidReserved) {
    if (same_ignoring_case(name, word))
      fail(fmt::format("{} is a reserved word or the system's own (names ignore case)", word));
  }
}

void check_frame_name(std::string_view name) {
  if (name.empty()) throw InputError("the frame name is empty");
  for (const char c : name) {
    if (std::isalnum(static_cast<unsigned char>(c)) == 0 && c != '_' && c != '/') {
      throw InputError(fmt::format("'{}' in the frame name \"{}\": use letters, digits, '_' or '/'", c, name));
    }
  }
}

std::string rapid_tooldata(const Eigen::Isometry3d& flange_tool, std::string_view name, const ToolLoad& load) {
  const auto t = calib::abb_position(flange_tool);
  const auto q = calib::abb_quaternion(flange_tool);
  const ToolLoad& l = effective_load(load);
  return fmt::format(
      "PERS tooldata {} := [TRUE,[[{:.3f},{:.3f},{:.3f}],[{:.7f},{:.7f},{:.7f},{:.7f}]],"
      "[{:.6g},[{:.6g},{:.6g},{:.6g}],[1,0,0,0],0,0,0]];",
      name, t[0], t[1], t[2], q[0], q[1], q[2], q[3], l.mass_kg, l.cog_mm[0], l.cog_mm[1], l.cog_mm[2]);
}

std::string load_warning(const ToolLoad& load) {
  if (load.set()) return {};
  const ToolLoad& p = kPlaceholderLoad;
  return fmt::format(
      "the load [{:.6g} kg at ({:.6g},{:.6g},{:.6g}) mm] is a placeholder: set robot.tool_load "
      "(mass_kg, cog_mm in tool0) in the configuration, or identify it (LoadIdentify), before use",
      p.mass_kg, p.cog_mm[0], p.cog_mm[1], p.cog_mm[2]);
}

std::string rapid_module_text(const ToolText& tool) {
  check_rapid_name(tool.tool_name);
  const Eigen::Isometry3d x = flange_from_tool(tool.flange_sensor, tool.frame);
  std::string text = "MODULE HandEyeTool\n";
  text +=
      fmt::format("  ! Hand-eye X from handeye: tool0 <- {} ({}).\n", tool.tool_name, frame_description(tool.frame));
  if (tool.load.set()) {
    text +=
        fmt::format("  ! Load from robot.tool_load: {:.6g} kg, centre of gravity ({:.6g},{:.6g},{:.6g}) mm in tool0.\n",
                    tool.load.mass_kg, tool.load.cog_mm[0], tool.load.cog_mm[1], tool.load.cog_mm[2]);
  } else {
    text += "  ! WARNING: " + load_warning(tool.load) + ".\n";
  }
  text += "  " + rapid_tooldata(x, tool.tool_name, tool.load) + "\n";
  text += "ENDMODULE\n";
  return text;
}

std::string ros_text(const ToolText& tool) {
  check_frame_name(tool.child_frame);
  const Eigen::Isometry3d x = flange_from_tool(tool.flange_sensor, tool.frame);
  const Eigen::Vector3d t = x.translation() / 1000.0;
  Eigen::Quaterniond q(x.rotation());
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const int m = kMetreDecimals, k = kQuaternionDecimals;
  std::string text = fmt::format(
      "ros2 run tf2_ros static_transform_publisher --x {:.{}f} --y {:.{}f} --z {:.{}f} --qx {:.{}f} --qy {:.{}f} "
      "--qz {:.{}f} --qw {:.{}f} --frame-id tool0 --child-frame-id {}\n",
      t.x(), m, t.y(), m, t.z(), m, q.x(), k, q.y(), k, q.z(), k, q.w(), k, tool.child_frame);
  text += fmt::format(
      "# tf2 static transform (geometry_msgs/TransformStamped): tool0 <- {} ({}), metres, quaternion x y z w\n"
      "header:\n  frame_id: tool0\nchild_frame_id: {}\ntransform:\n"
      "  translation:\n    x: {:.{}f}\n    y: {:.{}f}\n    z: {:.{}f}\n"
      "  rotation:\n    x: {:.{}f}\n    y: {:.{}f}\n    z: {:.{}f}\n    w: {:.{}f}\n",
      tool.child_frame, frame_description(tool.frame), tool.child_frame, t.x(), m, t.y(), m, t.z(), m, q.x(), k, q.y(),
      k, q.z(), k, q.w(), k);
  return text;
}

std::string urdf_text(const ToolText& tool) {
  check_frame_name(tool.child_frame);
  const Eigen::Isometry3d x = flange_from_tool(tool.flange_sensor, tool.frame);
  const Eigen::Vector3d t = x.translation() / 1000.0;
  const EulerZyx e = euler_zyx(x.rotation());
  const int m = kMetreDecimals, r = kRadianDecimals;
  return fmt::format(
      "<!-- tool0 <- {} ({}); rpy fixed-axis: R = Rz(yaw) Ry(pitch) Rx(roll) -->\n"
      "<joint name=\"tool0_to_{}\" type=\"fixed\">\n"
      "  <parent link=\"tool0\"/>\n  <child link=\"{}\"/>\n"
      "  <origin xyz=\"{:.{}f} {:.{}f} {:.{}f}\" rpy=\"{:.{}f} {:.{}f} {:.{}f}\"/>\n"
      "</joint>\n",
      tool.child_frame, frame_description(tool.frame), tool.child_frame, tool.child_frame, t.x(), m, t.y(), m, t.z(), m,
      e.x, r, e.y, r, e.z, r);
}

std::string matrix_text(const ToolText& tool) {
  const Eigen::Matrix4d x = flange_from_tool(tool.flange_sensor, tool.frame).matrix();
  std::string text =
      fmt::format("# tool0 <- {} ({}), 4x4, translation in mm\n", tool.tool_name, frame_description(tool.frame));
  for (int row = 0; row < 4; ++row) {
    text += fmt::format("{:13.9f} {:13.9f} {:13.9f} {:13.6f}\n", x(row, 0), x(row, 1), x(row, 2), x(row, 3));
  }
  return text;
}

std::string human_tool_text(const ToolText& tool) {
  const Eigen::Isometry3d x = flange_from_tool(tool.flange_sensor, tool.frame);
  const EulerZyx e = euler_zyx(x.rotation());
  std::string text = fmt::format("  tool frame: {} ({})\n", to_string(tool.frame), frame_description(tool.frame));
  text += fmt::format("  RobotStudio orientation, Euler ZYX deg: x {:.4f}, y {:.4f}, z {:.4f}  (R = Rz Ry Rx)\n",
                      degrees(e.x), degrees(e.y), degrees(e.z));
  text += "  " + rapid_tooldata(x, tool.tool_name, tool.load) + "\n";
  if (!tool.load.set()) text += "  warning: " + load_warning(tool.load) + "\n";
  return text;
}

}  // namespace handeye
