#pragma once
// The hand-eye X as text a cell engineer pastes: a RAPID module with a PERS tooldata, a ROS
// static_transform_publisher line and tf2 YAML, a URDF <origin>, a 4x4 matrix, and the lines the
// human summary adds (RobotStudio's Euler angles, the load). Pure text from a transform: `handeye
// solve` and `handeye result` both print through these functions (docs/dataset-format.md).
#include "handeye/io/tool_load.h"

#include <Eigen/Geometry>

#include <array>
#include <optional>
#include <string>
#include <string_view>

namespace handeye {

enum class TransformFormat { json, human, rapid, ros, urdf, matrix };
std::optional<TransformFormat> parse_transform_format(std::string_view name);

// Which frame the tool is. `sensor`: the solver's sensor frame, z the range axis pointing back at
// the flange. `beam`: z along the laser, away from the sensor (a normal ABB tool's z): the sensor
// frame turned 180 degrees about its x.
enum class ToolFrame { sensor, beam };
std::optional<ToolFrame> parse_tool_frame(std::string_view name);
const char* to_string(ToolFrame frame);

// sensor <- tool: the identity for `sensor`, diag(1, -1, -1) for `beam` (exact, no trigonometry).
Eigen::Matrix3d sensor_from_tool(ToolFrame frame);
// flange <- tool from flange <- sensor.
Eigen::Isometry3d flange_from_tool(const Eigen::Isometry3d& flange_sensor, ToolFrame frame);

// Fixed-axis roll-pitch-yaw: R = Rz(z) * Ry(y) * Rx(x), radians, y in [-pi/2, pi/2]. This is URDF's
// rpy and RobotStudio's "Euler ZYX". At y = +-pi/2 only z - x (or z + x) is defined: x is then 0.
struct EulerZyx {
  double x = 0.0, y = 0.0, z = 0.0;
};
EulerZyx euler_zyx(const Eigen::Matrix3d& rotation);
Eigen::Matrix3d rotation_from_euler_zyx(const EulerZyx& angles);

// A RAPID identifier: a letter first, then letters, digits or '_', at most 32 characters. Throws
// InputError naming `what` and the rule broken.
void check_rapid_name(std::string_view name, std::string_view what = "tool name");
// A ROS frame id (tf2, URDF): letters, digits, '_' and '/'. Throws InputError naming the character.
void check_frame_name(std::string_view name);

// What every format prints: the tool, its name and load, and the names of the frames.
struct ToolText {
  Eigen::Isometry3d flange_sensor = Eigen::Isometry3d::Identity();  // the solver's X
  ToolFrame frame = ToolFrame::sensor;
  std::string tool_name = "tGocator";   // RAPID tooldata
  std::string child_frame = "gocator";  // ROS / URDF frame of the tool
  ToolLoad load;                        // unset: kPlaceholderLoad and a warning
};

// PERS tooldata <name> := [TRUE,[[x,y,z],[q1,q2,q3,q4]],[mass,[cx,cy,cz],[1,0,0,0],0,0,0]];
// position 3 decimals (mm), quaternion 7 decimals: a unit quaternion to the 6 digits the
// controller checks, and as fine as RAPID's single-precision num holds.
std::string rapid_tooldata(const Eigen::Isometry3d& flange_tool, std::string_view name = "tGocator",
                           const ToolLoad& load = {});
// The warning while the load is unset, empty once it is set.
std::string load_warning(const ToolLoad& load);

std::string rapid_module_text(const ToolText& tool);  // MODULE HandEyeTool ... ENDMODULE
std::string ros_text(const ToolText& tool);           // the publisher command line, then tf2 YAML
std::string urdf_text(const ToolText& tool);          // <origin xyz=".." rpy=".."/> (m, rad)
std::string matrix_text(const ToolText& tool);        // 4 rows of 4 numbers, translation in mm
std::string human_tool_text(const ToolText& tool);    // the frame, Euler ZYX, tooldata, load warning

}  // namespace handeye
