// The pasteable formats of X: each is parsed back here, as a person or a tool would read it, and
// must give the transform printed (within the digits printed), also at pitch 90 deg.
#include "handeye/records/transform_formats.h"

#include "handeye/calib/abb_pose.h"
#include "handeye/common/errors.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

namespace handeye {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Isometry3d pose(double x, double y, double z, double roll_deg, double pitch_deg, double yaw_deg) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  p.linear() = rotation_from_euler_zyx({roll_deg * kDeg, pitch_deg * kDeg, yaw_deg * kDeg});
  p.translation() = Eigen::Vector3d(x, y, z);
  return p;
}

// The bracket drawing's X (180 deg about flange x, 370 mm out) a little off, and two near or at
// the singularity of roll-pitch-yaw.
std::vector<Eigen::Isometry3d> transforms() {
  return {pose(4.125, -3.5, 371.25, 178.0, 1.5, -2.25), pose(-12.0, 55.5, 120.75, 33.0, 89.9999, -40.0),
          pose(1.0, 2.0, 3.0, 0.0, 90.0, 25.0), pose(0.5, 0.25, 250.0, 10.0, -90.0, 0.0)};
}

double number_after(const std::string& text, const std::string& label) {
  const auto at = text.find(label);
  if (at == std::string::npos) throw std::runtime_error("no \"" + label + "\" in:\n" + text);
  return std::stod(text.substr(at + label.size()));
}

std::vector<double> numbers_in(const std::string& text) {
  std::vector<double> out;
  static const std::regex number(R"([-+]?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?)");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), number); it != std::sregex_iterator(); ++it) {
    out.push_back(std::stod(it->str()));
  }
  return out;
}

void expect_same(const Eigen::Isometry3d& got, const Eigen::Isometry3d& want, double mm, double rotation,
                 const std::string& what) {
  EXPECT_LE((got.translation() - want.translation()).cwiseAbs().maxCoeff(), mm) << what;
  EXPECT_LE((got.linear() - want.linear()).cwiseAbs().maxCoeff(), rotation) << what << "\n"
                                                                            << got.linear() << "\nwant\n"
                                                                            << want.linear();
}

ToolText tool_of(const Eigen::Isometry3d& x, ToolFrame frame = ToolFrame::sensor) {
  ToolText t;
  t.flange_sensor = x;
  t.frame = frame;
  return t;
}

TEST(TransformFormats, EulerZyxIsFixedAxisRollPitchYaw) {
  const Eigen::Matrix3d r =
      (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const EulerZyx e = euler_zyx(r);
  EXPECT_NEAR(e.x, 0.1, 1e-14);
  EXPECT_NEAR(e.y, 0.2, 1e-14);
  EXPECT_NEAR(e.z, 0.3, 1e-14);
  for (const auto& x : transforms()) {
    EXPECT_LE((rotation_from_euler_zyx(euler_zyx(x.linear())) - x.linear()).cwiseAbs().maxCoeff(), 1e-11);
  }
}

TEST(TransformFormats, BeamFrameIsTheSensorFrameTurnedHalfAboutX) {
  for (const auto& x : transforms()) {
    const Eigen::Isometry3d beam = flange_from_tool(x, ToolFrame::beam);
    const Eigen::Isometry3d composition = x.inverse() * beam;
    EXPECT_LE((composition.linear() - Eigen::Matrix3d(Eigen::Vector3d(1, -1, -1).asDiagonal())).cwiseAbs().maxCoeff(),
              1e-12);
    EXPECT_LE(composition.translation().norm(), 1e-12);
    EXPECT_EQ(beam.translation(), x.translation());
    EXPECT_EQ(Eigen::Vector3d(beam.linear().col(2)), Eigen::Vector3d(-x.linear().col(2)));  // z along the laser
    EXPECT_EQ(Eigen::Vector3d(beam.linear().col(0)), Eigen::Vector3d(x.linear().col(0)));   // x along the line
    EXPECT_EQ(flange_from_tool(x, ToolFrame::sensor).matrix(), x.matrix());
  }
}

TEST(TransformFormats, RapidModuleParsesBackWithAUnitFloat32Quaternion) {
  for (const auto frame : {ToolFrame::sensor, ToolFrame::beam}) {
    for (const auto& x : transforms()) {
      const std::string text = rapid_module_text(tool_of(x, frame));
      ASSERT_EQ(text.rfind("MODULE HandEyeTool\n", 0), 0u) << text;
      ASSERT_NE(text.find("\nENDMODULE\n"), std::string::npos) << text;
      const auto decl = text.find("PERS tooldata tGocator := [TRUE,[[");
      ASSERT_NE(decl, std::string::npos) << text;
      const std::vector<double> v = numbers_in(text.substr(decl + std::string("PERS tooldata tGocator := ").size()));
      ASSERT_GE(v.size(), 13u) << text;
      const Eigen::Isometry3d back = calib::isometry_from_abb({v[0], v[1], v[2]}, {v[3], v[4], v[5], v[6]});
      expect_same(back, flange_from_tool(x, frame), 0.0005, 2e-7, text);
      // The controller holds num as float32 and checks the quaternion's norm.
      float norm2 = 0.0F;
      for (int k = 3; k < 7; ++k) norm2 += static_cast<float>(v[k]) * static_cast<float>(v[k]);
      EXPECT_NEAR(norm2, 1.0F, 1e-6F) << text;
      // The placeholder load, with the warning in the module's comment.
      EXPECT_EQ(std::vector<double>(v.begin() + 7, v.begin() + 11), (std::vector<double>{1.5, 0.0, 0.0, 60.0}));
      EXPECT_NE(text.find("! WARNING: the load [1.5 kg at (0,0,60) mm] is a placeholder"), std::string::npos) << text;
    }
  }
}

TEST(TransformFormats, RapidCarriesTheConfiguredLoadAndName) {
  ToolText t = tool_of(transforms()[0]);
  t.tool_name = "tLaser_2";
  t.load = {0.82, {1.5, -2.0, 55.25}};
  const std::string text = rapid_module_text(t);
  EXPECT_NE(text.find("PERS tooldata tLaser_2 := [TRUE,[["), std::string::npos) << text;
  EXPECT_NE(text.find("]],[0.82,[1.5,-2,55.25],[1,0,0,0],0,0,0]];"), std::string::npos) << text;
  EXPECT_EQ(text.find("WARNING"), std::string::npos) << text;
  EXPECT_EQ(human_tool_text(t).find("warning"), std::string::npos);
  EXPECT_NE(
      human_tool_text(tool_of(transforms()[0])).find("warning: the load [1.5 kg at (0,0,60) mm] is a placeholder"),
      std::string::npos);
}

TEST(TransformFormats, RapidNamesAreChecked) {
  EXPECT_NO_THROW(check_rapid_name("tGocator"));
  EXPECT_NO_THROW(check_rapid_name("t_2"));
  EXPECT_NO_THROW(check_rapid_name(std::string(32, 'a')));
  const auto message = [](const std::string& name) {
    try {
      check_rapid_name(name);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(std::string(33, 'a')),
            "tool name \"" + std::string(33, 'a') + "\" is not a RAPID name: 33 characters, at most 32");
  EXPECT_EQ(message("2tool"), "tool name \"2tool\" is not a RAPID name: the first character must be a letter");
  EXPECT_EQ(message("t-gocator"), "tool name \"t-gocator\" is not a RAPID name: '-' is not a letter, digit or '_'");
  EXPECT_EQ(message(""), "tool name \"\" is not a RAPID name: it is empty");
  // Reserved words and the system's own data, in any case: the module would not load.
  EXPECT_EQ(message("Pers"),
            "tool name \"Pers\" is not a RAPID name: PERS is a reserved word or the system's own (names ignore case)");
  EXPECT_NE(message("tool0").find("TOOL0 is a reserved word or the system's own"), std::string::npos);
  EXPECT_NE(message("endModule").find("ENDMODULE"), std::string::npos);
  EXPECT_NO_THROW(check_rapid_name("tool1"));
  ToolText t = tool_of(transforms()[0]);
  t.tool_name = "bad name";
  EXPECT_THROW(rapid_module_text(t), InputError);
}

TEST(TransformFormats, FrameNamesAreChecked) {
  EXPECT_NO_THROW(check_frame_name("gocator/laser_1"));
  try {
    check_frame_name("gocator laser");
    ADD_FAILURE() << "a space accepted";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "' ' in the frame name \"gocator laser\": use letters, digits, '_' or '/'");
  }
  EXPECT_THROW(check_frame_name(""), InputError);
  // The formats that print it check it too, not only the command line.
  ToolText t = tool_of(transforms()[0]);
  t.child_frame = "a\nb";
  EXPECT_THROW(ros_text(t), InputError);
  EXPECT_THROW(urdf_text(t), InputError);
}

TEST(TransformFormats, RosLineAndYamlParseBack) {
  for (const auto frame : {ToolFrame::sensor, ToolFrame::beam}) {
    for (const auto& x : transforms()) {
      const std::string text = ros_text(tool_of(x, frame));
      ASSERT_EQ(text.rfind("ros2 run tf2_ros static_transform_publisher --x ", 0), 0u) << text;
      EXPECT_NE(text.find(" --frame-id tool0 --child-frame-id gocator\n"), std::string::npos) << text;
      const auto yaml_at = text.find("\nheader:\n  frame_id: tool0\nchild_frame_id: gocator\ntransform:\n");
      ASSERT_NE(yaml_at, std::string::npos) << text;
      const std::string line = text.substr(0, yaml_at), yaml = text.substr(yaml_at);
      const auto from = [](double tx, double ty, double tz, double qx, double qy, double qz, double qw) {
        Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
        p.linear() = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix();
        p.translation() = Eigen::Vector3d(tx, ty, tz) * 1000.0;  // metres
        return p;
      };
      const Eigen::Isometry3d want = flange_from_tool(x, frame);
      expect_same(from(number_after(line, "--x "), number_after(line, "--y "), number_after(line, "--z "),
                       number_after(line, "--qx "), number_after(line, "--qy "), number_after(line, "--qz "),
                       number_after(line, "--qw ")),
                  want, 1e-6, 5e-9, line);
      const std::string translation = yaml.substr(yaml.find("translation:")),
                        rotation = yaml.substr(yaml.find("rotation:"));
      expect_same(from(number_after(translation, "x: "), number_after(translation, "y: "),
                       number_after(translation, "z: "), number_after(rotation, "x: "), number_after(rotation, "y: "),
                       number_after(rotation, "z: "), number_after(rotation, "w: ")),
                  want, 1e-6, 5e-9, yaml);
    }
  }
}

TEST(TransformFormats, UrdfOriginParsesBack) {
  for (const auto frame : {ToolFrame::sensor, ToolFrame::beam}) {
    for (const auto& x : transforms()) {
      const std::string text = urdf_text(tool_of(x, frame));
      std::smatch m;
      ASSERT_TRUE(std::regex_search(text, m, std::regex(R"re(<origin xyz="([^"]*)" rpy="([^"]*)"/>)re"))) << text;
      std::istringstream xyz(m[1].str()), rpy(m[2].str());
      double tx, ty, tz, roll, pitch, yaw;
      xyz >> tx >> ty >> tz;
      rpy >> roll >> pitch >> yaw;
      ASSERT_FALSE(xyz.fail() || rpy.fail()) << text;
      Eigen::Isometry3d back = Eigen::Isometry3d::Identity();
      // URDF: fixed-axis roll about x, then pitch about y, then yaw about z.
      back.linear() =
          (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
              .toRotationMatrix();
      back.translation() = Eigen::Vector3d(tx, ty, tz) * 1000.0;
      expect_same(back, flange_from_tool(x, frame), 1e-6, 5e-9, text);
      EXPECT_NE(text.find("<parent link=\"tool0\"/>"), std::string::npos);
    }
  }
}

TEST(TransformFormats, MatrixParsesBack) {
  for (const auto frame : {ToolFrame::sensor, ToolFrame::beam}) {
    for (const auto& x : transforms()) {
      const std::string text = matrix_text(tool_of(x, frame));
      const std::vector<double> v = numbers_in(text.substr(text.find('\n') + 1));
      ASSERT_EQ(v.size(), 16u) << text;
      Eigen::Isometry3d back;
      for (int row = 0; row < 4; ++row)
        for (int col = 0; col < 4; ++col) back.matrix()(row, col) = v[static_cast<std::size_t>(4 * row + col)];
      EXPECT_EQ(back.matrix().row(3), Eigen::RowVector4d(0, 0, 0, 1)) << text;
      expect_same(back, flange_from_tool(x, frame), 1e-6, 5e-10, text);
    }
  }
}

TEST(TransformFormats, HumanEulerAnglesParseBack) {
  for (const auto frame : {ToolFrame::sensor, ToolFrame::beam}) {
    for (const auto& x : transforms()) {
      const std::string text = human_tool_text(tool_of(x, frame));
      const std::string line = text.substr(text.find("Euler ZYX deg:"));
      const EulerZyx e{number_after(line, " x ") * kDeg, number_after(line, " y ") * kDeg,
                       number_after(line, " z ") * kDeg};
      EXPECT_LE((rotation_from_euler_zyx(e) - flange_from_tool(x, frame).linear()).cwiseAbs().maxCoeff(), 2e-6) << text;
      EXPECT_NE(text.find(std::string("tool frame: ") + to_string(frame)), std::string::npos) << text;
    }
  }
}

}  // namespace
}  // namespace handeye
