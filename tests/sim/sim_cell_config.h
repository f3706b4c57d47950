#pragma once
// What the planner's and the cell's tests share: the shipped simulated cell's configuration, and a
// planned flange pose as an isometry.
#include "handeye/calib/abb_pose.h"
#include "handeye/io/config.h"

#include <Eigen/Geometry>

#include <filesystem>

namespace handeye::sim_cell_testing {

inline Config sim_config() {
  return load_config_file(std::filesystem::path(HANDEYE_SOURCE_DIR) / "config/sim.json");
}

inline Eigen::Isometry3d iso(const Pose& p) {
  return calib::isometry_from_abb(p.position_mm, p.quaternion);
}

}  // namespace handeye::sim_cell_testing
