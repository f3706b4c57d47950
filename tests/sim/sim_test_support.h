#pragma once
// Helpers shared by the sensor model's tests: placing the sensor where a test wants it.
#include "handeye/gocator/sensor_geometry.h"
#include "handeye/sensor_model/profile_renderer.h"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>

namespace handeye::sensor_model::testing {

inline constexpr double kDeg = std::numbers::pi / 180.0;

// Sensor looking straight down (sensor z = base z), laser line along base x, then tilted.
inline Eigen::Matrix3d upright_sensor(double tilt_about_x_deg = 0.0, double tilt_about_y_deg = 0.0) {
  return (Eigen::AngleAxisd(tilt_about_x_deg * kDeg, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(tilt_about_y_deg * kDeg, Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

// The sensor pose in base that puts the sphere centre at `centre_in_sensor`.
inline Eigen::Isometry3d sensor_seeing(const Scene& scene, const Eigen::Matrix3d& orientation,
                                       const Eigen::Vector3d& centre_in_sensor) {
  Eigen::Isometry3d s = Eigen::Isometry3d::Identity();
  s.linear() = orientation;
  s.translation() = Eigen::Vector3d(scene.sphere.center_base_mm.data()) - orientation * centre_in_sensor;
  return s;
}

// The TRUE flange pose that gives this sensor pose: B = S X^-1.
inline Eigen::Isometry3d flange_for(const Scene& scene, const Eigen::Isometry3d& sensor) {
  return sensor * to_isometry(scene.true_hand_eye).inverse();
}

inline double bin_x(const SimProfile& p, std::size_t i) {
  return p.x_start_mm + p.x_step_mm * static_cast<double>(i);
}

}  // namespace handeye::sensor_model::testing
