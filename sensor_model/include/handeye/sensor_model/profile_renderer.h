#pragma once
// Renders one Gocator 2340 profile of the scene: the laser fan (y = 0 of the sensor frame) is
// ray-cast against the sphere, its stem and the table; a point is kept when the camera sees it
// (line of sight from the point to the camera not blocked, surface facing the camera) and it lies
// inside the measurement range and field of view. The hits are resampled onto the sensor's uniform
// x grid as a resampled (type 6) profile would be, then the noise model is applied.
//
// Pure: scene + TRUE flange pose in, profile out; the random generator is passed in (none: no
// noise). See docs/simulated-cell.md for the model and what it leaves out.
#include "handeye/sensor_model/scene.h"

#include <Eigen/Geometry>

#include <cstdint>
#include <random>
#include <vector>

namespace handeye::sensor_model {

enum class Surface : std::uint8_t { kNone = 0, kSphere, kStem, kTable };

// A uniform profile on the Gocator 2340's grid: z of bin i at x = x_start_mm + i * x_step_mm,
// NaN where there is no point. surface[i] says what the bin shows (kNone with NaN), for tests.
struct SimProfile {
  double x_start_mm = 0.0;
  double x_step_mm = 0.0;
  std::vector<double> z_mm;
  std::vector<Surface> surface;
  std::size_t valid_points() const;
};

Eigen::Isometry3d to_isometry(const Pose& pose);
Pose to_rigid_pose(const Eigen::Isometry3d& transform);

// The sensor frame in the base frame: flange pose B times hand-eye X.
Eigen::Isometry3d sensor_in_base(const Eigen::Isometry3d& flange_in_base, const Eigen::Isometry3d& hand_eye);

// noise_rng == nullptr, or scene.noise.enabled == false: exact geometry.
SimProfile render_profile(const Scene& scene, const Eigen::Isometry3d& true_flange_in_base, std::mt19937_64* noise_rng);

}  // namespace handeye::sensor_model
