#pragma once
// The sensor and its bracket as the robot's tool load: a configuration value (robot.tool_load)
// that the tooldata of every result format carries (handeye/records/transform_formats.h).
#include <array>

namespace handeye {

// The load in tool0 (the flange). A mass of 0 means "not identified yet": the tooldata then
// carries kPlaceholderLoad and a warning.
struct ToolLoad {
  double mass_kg = 0.0;
  std::array<double, 3> cog_mm{0.0, 0.0, 0.0};
  bool set() const { return mass_kg > 0.0; }
};

// What a tooldata carries while robot.tool_load is unset: a plausible mass so that the controller
// accepts the declaration, never one to run with.
inline constexpr ToolLoad kPlaceholderLoad{1.5, {0.0, 0.0, 60.0}};

}  // namespace handeye
