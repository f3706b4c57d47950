// The renderer against geometry worked out by hand: the circle in which the laser plane cuts the
// sphere, the table's line, the field-of-view and range limits, shadows, and the noise model.
#include "handeye/sensor_model/profile_renderer.h"
#include "sim_test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace handeye::sensor_model {
namespace {

namespace g2340 = gocator::g2340;
using testing::bin_x;
using testing::flange_for;
using testing::sensor_seeing;
using testing::upright_sensor;

Scene exact_scene() {
  Scene scene;
  scene.noise.enabled = false;
  return scene;
}

SimProfile render_at(const Scene& scene, const Eigen::Isometry3d& sensor, std::mt19937_64* rng = nullptr) {
  return render_profile(scene, flange_for(scene, sensor), rng);
}

struct CircleResiduals {
  std::size_t count = 0;
  double max_abs = 0.0;
  double rms = 0.0;
  double min_dz = 1e9;     // lowest point relative to the circle centre
  double max_abs_x = 0.0;  // farthest point from the circle centre along x
};

CircleResiduals circle_residuals(const SimProfile& p, double xc, double zc, double r) {
  CircleResiduals res;
  double sum = 0.0;
  for (std::size_t i = 0; i < p.z_mm.size(); ++i) {
    if (p.surface[i] != Surface::kSphere) continue;
    const double e = std::hypot(bin_x(p, i) - xc, p.z_mm[i] - zc) - r;
    ++res.count;
    sum += e * e;
    res.max_abs = std::max(res.max_abs, std::abs(e));
    res.min_dz = std::min(res.min_dz, p.z_mm[i] - zc);
    res.max_abs_x = std::max(res.max_abs_x, std::abs(bin_x(p, i) - xc));
  }
  if (res.count > 0) res.rms = std::sqrt(sum / static_cast<double>(res.count));
  return res;
}

TEST(ProfileRenderer, OutputUsesTheSensorsUniformGrid) {
  const Scene scene = exact_scene();
  const SimProfile p = render_at(scene, sensor_seeing(scene, upright_sensor(), {0, 6, 0}));
  EXPECT_EQ(p.z_mm.size(), g2340::kPointsPerProfile);
  EXPECT_EQ(p.surface.size(), g2340::kPointsPerProfile);
  EXPECT_DOUBLE_EQ(p.x_start_mm, -97.0);
  EXPECT_NEAR(p.x_start_mm + p.x_step_mm * 1279, 97.0, 1e-9);
}

TEST(ProfileRenderer, SphereArcLiesOnTheAnalyticCircle) {
  const Scene scene = exact_scene();
  const double radius = scene.sphere.radius_mm;
  for (double d : {-10.0, -6.0, -3.0, 0.0, 3.0, 6.0, 10.0}) {
    for (double xc : {-35.0, 0.0, 25.0}) {
      for (double zc : {-60.0, 0.0, 60.0}) {
        SCOPED_TRACE("d " + std::to_string(d) + " xc " + std::to_string(xc) + " zc " + std::to_string(zc));
        const SimProfile p = render_at(scene, sensor_seeing(scene, upright_sensor(), {xc, d, zc}));
        const double r = std::sqrt(radius * radius - d * d);
        const CircleResiduals res = circle_residuals(p, xc, zc, r);
        // The visible arc spans a good part of the circle's top half: bins over at least 1.2 r.
        EXPECT_GT(static_cast<double>(res.count) * p.x_step_mm, 1.2 * r);
        // Resampling interpolates between rays 0.08-0.15 mm apart: chord error < 1 um.
        EXPECT_LT(res.max_abs, 1e-3);
        // The laser comes from above: only the upper half is lit.
        EXPECT_GT(res.min_dz, -1e-6);
      }
    }
  }
}

TEST(ProfileRenderer, TiltedSensorStillCutsTheAnalyticCircle) {
  const Scene scene = exact_scene();
  const double radius = scene.sphere.radius_mm;
  for (auto [ax, ay] : {std::pair{20.0, 0.0}, {0.0, -25.0}, {15.0, 15.0}}) {
    const Eigen::Vector3d centre(8.0, -5.0, -10.0);
    const SimProfile p = render_at(scene, sensor_seeing(scene, upright_sensor(ax, ay), centre));
    const double r = std::sqrt(radius * radius - centre.y() * centre.y());
    const CircleResiduals res = circle_residuals(p, centre.x(), centre.z(), r);
    EXPECT_GT(res.count, 50u);
    EXPECT_LT(res.max_abs, 1e-3);
  }
}

TEST(ProfileRenderer, TableAppearsAtItsAnalyticHeightOutsideTheSphereShadow) {
  const Scene scene = exact_scene();
  const Eigen::Vector3d centre(0.0, 0.0, 0.0);  // laser plane through the sphere centre
  const SimProfile p = render_at(scene, sensor_seeing(scene, upright_sensor(), centre));
  const double table_z = centre.z() - (scene.sphere.center_base_mm[2] - scene.table.top_z_mm);
  std::size_t table_points = 0;
  for (std::size_t i = 0; i < p.z_mm.size(); ++i) {
    if (p.surface[i] != Surface::kTable) continue;
    ++table_points;
    EXPECT_NEAR(p.z_mm[i], table_z, 1e-9);
    // Rays from the apex that pass the sphere are blocked: its shadow on the table is wider than
    // the sphere by the ratio of the distances from the apex.
    const double shadow = scene.sphere.radius_mm * (g2340::kFanApexZMm - table_z) / (g2340::kFanApexZMm - centre.z());
    EXPECT_GT(std::abs(bin_x(p, i)), 0.99 * shadow) << "table point in the sphere's shadow at x " << bin_x(p, i);
  }
  EXPECT_GT(table_points, 800u);
}

TEST(ProfileRenderer, FieldOfViewLimitsTheLineAtEveryDistance) {
  Scene scene = exact_scene();
  scene.sphere.center_base_mm = {5000.0, 0.0, 50.0};  // far out of sight: the table alone
  for (double distance : {200.0, 250.0, 295.0, 350.0, 395.0}) {
    SCOPED_TRACE("table at " + std::to_string(distance) + " mm");
    // Sensor upright at `distance` above the table top.
    Eigen::Isometry3d sensor = Eigen::Isometry3d::Identity();
    sensor.translation() = Eigen::Vector3d(0.0, 0.0, scene.table.top_z_mm + distance - g2340::kStandoffCentreMm);
    const SimProfile p = render_at(scene, sensor);
    const double z = g2340::z_at_distance(distance);
    const double half = g2340::fov_half_width_at(z);
    double x_min = 1e9, x_max = -1e9;
    std::size_t count = 0;
    for (std::size_t i = 0; i < p.z_mm.size(); ++i) {
      if (std::isnan(p.z_mm[i])) continue;
      ++count;
      EXPECT_NEAR(p.z_mm[i], z, 1e-9);
      x_min = std::min(x_min, bin_x(p, i));
      x_max = std::max(x_max, bin_x(p, i));
    }
    EXPECT_LE(x_max, half + 1e-9);
    EXPECT_GE(x_min, -half - 1e-9);
    EXPECT_GT(x_max, half - 2 * p.x_step_mm);
    EXPECT_LT(x_min, -half + 2 * p.x_step_mm);
    EXPECT_NEAR(static_cast<double>(count), 2 * half / p.x_step_mm, 3.0);  // no holes
  }
}

TEST(ProfileRenderer, NothingOutsideTheMeasurementRange) {
  Scene scene = exact_scene();
  scene.sphere.center_base_mm = {5000.0, 0.0, 50.0};
  for (double distance : {150.0, 189.0, 401.0, 450.0}) {
    Eigen::Isometry3d sensor = Eigen::Isometry3d::Identity();
    sensor.translation() = Eigen::Vector3d(0.0, 0.0, scene.table.top_z_mm + distance - g2340::kStandoffCentreMm);
    EXPECT_EQ(render_at(scene, sensor).valid_points(), 0u) << "table at " << distance << " mm";
  }
}

TEST(ProfileRenderer, TiltedTableIsCutWhereItLeavesTheRange) {
  Scene scene = exact_scene();
  scene.sphere.center_base_mm = {5000.0, 0.0, 50.0};
  // Rolled 30 deg about y: the table's line rises across x and crosses the far end of the range.
  Eigen::Isometry3d sensor = Eigen::Isometry3d::Identity();
  sensor.linear() = upright_sensor(0.0, 30.0);
  sensor.translation() = Eigen::Vector3d(0.0, 0.0, 60.0) - sensor.linear() * Eigen::Vector3d(0, 0, 0);
  const SimProfile p = render_at(scene, sensor);
  // Table plane in the sensor frame: n . q = n . t where n is base z seen from the sensor.
  const Eigen::Isometry3d base_to_sensor = sensor.inverse();
  const Eigen::Vector3d n = base_to_sensor.linear() * Eigen::Vector3d::UnitZ();
  const double offset = n.dot(base_to_sensor * Eigen::Vector3d(0, 0, scene.table.top_z_mm));
  std::size_t count = 0;
  for (std::size_t i = 0; i < p.z_mm.size(); ++i) {
    const double x = bin_x(p, i);
    const double z_line = (offset - n.x() * x) / n.z();
    const bool measurable = g2340::in_measurement_area(x, z_line);
    if (std::isnan(p.z_mm[i])) {
      // A bin may stay empty only right at the boundary of the measurement area.
      EXPECT_FALSE(measurable && g2340::in_measurement_area(x, z_line + 0.2) &&
                   g2340::in_measurement_area(x, z_line - 0.2))
          << "hole at x " << x;
      continue;
    }
    ++count;
    EXPECT_TRUE(measurable) << x;
    EXPECT_NEAR(p.z_mm[i], z_line, 1e-6);
  }
  EXPECT_GT(count, 100u);
  EXPECT_LT(count, g2340::kPointsPerProfile);
}

TEST(ProfileRenderer, CameraSideOfTheCutHidesPartOfTheArc) {
  // The camera sits on the +y side of the laser plane, kCameraYMm beside the emitter. With the
  // sphere centre on that side the bulge of the sphere hides the lower flanks of the lit arc: a
  // point of the circle is seen while its normal faces the camera, n . (camera - p) > 0, which
  // near the sphere is z - zc > d * y_cam / (z_cam - zc) for a centre at (0, d, zc). On the other
  // side the camera sees all of the lit upper half.
  const Scene scene = exact_scene();
  const double d = 9.0;
  const double r = std::sqrt(12.7 * 12.7 - d * d);
  const auto toward = circle_residuals(render_at(scene, sensor_seeing(scene, upright_sensor(), {0, +d, 0})), 0, 0, r);
  const auto away = circle_residuals(render_at(scene, sensor_seeing(scene, upright_sensor(), {0, -d, 0})), 0, 0, r);
  // n = (x, -d, z) / R and camera - p = (-x, y_cam, z_cam - z) with x^2 + z^2 = r^2 give
  // n . (camera - p) > 0  <=>  z > (r^2 + d * y_cam) / z_cam.
  const double z_seen = (r * r + d * g2340::kCameraYMm) / g2340::kCameraZMm;  // about 3.6 mm
  const double x_seen = std::sqrt(r * r - z_seen * z_seen);
  // The last lit ray falls up to one ray spacing (about 0.13 mm on the flank) short of the limit.
  EXPECT_LE(toward.max_abs_x, x_seen + 1e-6);
  EXPECT_GT(toward.max_abs_x, x_seen - 0.3);
  EXPECT_LE(away.max_abs_x, r + 1e-6);
  EXPECT_GT(away.max_abs_x, r - 0.3);
  EXPECT_LT(toward.count, away.count);
  EXPECT_LT(toward.max_abs, 1e-3);
  EXPECT_LT(away.max_abs, 1e-3);
}

TEST(ProfileRenderer, NoiseGrowsWithDistanceAndFollowsTheModel) {
  Scene scene;
  scene.noise.dropout_probability = 0.0;
  scene.noise.spike_probability = 0.0;
  std::mt19937_64 rng(42);
  for (auto [zc, sigma] : {std::pair{90.0, 0.01}, {-100.0, 0.04}}) {
    // Cut near the top of the sphere, so every sphere point is at about the same distance.
    const double d = 3.0;
    const double r = std::sqrt(12.7 * 12.7 - d * d);
    const double z_top = zc;  // circle centre; points lie within r above it
    double sum = 0.0;
    std::size_t count = 0;
    for (int k = 0; k < 20; ++k) {
      const SimProfile p = render_at(scene, sensor_seeing(scene, upright_sensor(), {0, -d, z_top - r}), &rng);
      const auto res = circle_residuals(p, 0, z_top - r, r);
      sum += res.rms * res.rms * static_cast<double>(res.count);
      count += res.count;
    }
    const double rms = std::sqrt(sum / static_cast<double>(count));
    // Resampled z noise is along z, the circle residual is radial: equal at the top, smaller on
    // the flanks; and sigma varies by < 15% over the arc's height.
    EXPECT_GT(rms, 0.6 * sigma) << "zc " << zc;
    EXPECT_LT(rms, 1.2 * sigma) << "zc " << zc;
  }
}

TEST(ProfileRenderer, SameSeedSameProfileOtherSeedOther) {
  const Scene scene;
  const Eigen::Isometry3d sensor = sensor_seeing(scene, upright_sensor(10, 5), {4, 6, 0});
  std::mt19937_64 a(7), b(7), c(8);
  const SimProfile pa = render_at(scene, sensor, &a), pb = render_at(scene, sensor, &b),
                   pc = render_at(scene, sensor, &c);
  ASSERT_EQ(pa.z_mm.size(), pb.z_mm.size());
  bool differs = false;
  for (std::size_t i = 0; i < pa.z_mm.size(); ++i) {
    if (std::isnan(pa.z_mm[i])) {
      EXPECT_TRUE(std::isnan(pb.z_mm[i]));
    } else {
      EXPECT_EQ(pa.z_mm[i], pb.z_mm[i]);
    }
    if (std::isnan(pa.z_mm[i]) != std::isnan(pc.z_mm[i]) || (!std::isnan(pa.z_mm[i]) && pa.z_mm[i] != pc.z_mm[i])) {
      differs = true;
    }
  }
  EXPECT_TRUE(differs);
}

TEST(ProfileRenderer, GrazingEndsOfTheArcDropOutAndSpikeTheTopDoesNot) {
  Scene scene;
  scene.noise.dropout_probability = 0.0;
  const double d = -4.0;  // away from the camera: the flanks are seen, only the laser grazes them
  const Eigen::Isometry3d sensor = sensor_seeing(scene, upright_sensor(), {0, d, 0});
  const SimProfile exact = render_at(exact_scene(), sensor);
  std::mt19937_64 rng(3);
  std::size_t top_total = 0, top_kept = 0, spikes = 0, flank_total = 0, flank_kept = 0;
  double flank_expected = 0.0, flank_variance = 0.0;
  for (int k = 0; k < 200; ++k) {
    const SimProfile p = render_at(scene, sensor, &rng);
    for (std::size_t i = 0; i < p.z_mm.size(); ++i) {
      if (exact.surface[i] != Surface::kSphere) continue;
      // Grazing: the smaller cosine between the normal and the laser ray / the line of sight.
      const Eigen::Vector3d point(bin_x(exact, i), 0.0, exact.z_mm[i]);
      const Eigen::Vector3d normal = (point - Eigen::Vector3d(0, d, 0)) / scene.sphere.radius_mm;
      const Eigen::Vector3d ray = (point - Eigen::Vector3d(0, 0, g2340::kFanApexZMm)).normalized();
      const Eigen::Vector3d sight = (Eigen::Vector3d(0, g2340::kCameraYMm, g2340::kCameraZMm) - point).normalized();
      const double grazing = std::min(-normal.dot(ray), normal.dot(sight));
      const bool kept = p.surface[i] == Surface::kSphere;
      if (grazing > 0.6) {
        ++top_total;
        top_kept += kept;
        if (kept && std::abs(p.z_mm[i] - exact.z_mm[i]) > 0.2) ++spikes;
      } else if (grazing < scene.noise.grazing_dropout_cos) {
        // Kept with probability cos / grazing_dropout_cos.
        const double keep = grazing / scene.noise.grazing_dropout_cos;
        ++flank_total;
        flank_kept += kept;
        flank_expected += keep;
        flank_variance += keep * (1.0 - keep);
      }
    }
  }
  ASSERT_GT(flank_total, 200u);
  ASSERT_GT(top_total, 1000u);
  EXPECT_EQ(top_kept, top_total);
  EXPECT_EQ(spikes, 0u);
  EXPECT_NEAR(static_cast<double>(flank_kept), flank_expected, 4.0 * std::sqrt(flank_variance) + 1.0);
}

}  // namespace
}  // namespace handeye::sensor_model
