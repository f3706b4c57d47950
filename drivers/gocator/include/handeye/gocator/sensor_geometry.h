#pragma once
// The Gocator 2340's measurement geometry in the project's sensor frame, as constexpr figures and
// helpers, so that the driver, the planner and the simulated cell agree on one description.
//
// Sensor frame (docs/calibration.md): x along the laser line, z the range axis increasing toward
// the sensor, y = z x x. The origin is the centre of the measurement range and of the field of
// view; a profile lies in y = 0. Distance from the sensor's reference face s = kStandoffCentreMm - z.
//
// Figures: LMI's Gocator 2340 datasheet (clearance
// 190 mm, range 190-400 mm, FOV 96 mm near to 194 mm far). The 1280 points per profile and the
// emitter/camera layout are not from a datasheet: they are this project's modelling choices and
// are marked as such below. Plain C++ (no Eigen): the driver and the fuzzers include it too.
#include <cmath>
#include <cstddef>

namespace handeye::gocator::g2340 {

// Datasheet figures (mm).
inline constexpr double kClearanceMm = 190.0;                             // sensor face to the near end of the range
inline constexpr double kRangeMm = 210.0;                                 // measurement range
inline constexpr double kFarDistanceMm = kClearanceMm + kRangeMm;         // 400
inline constexpr double kStandoffCentreMm = kClearanceMm + kRangeMm / 2;  // 295: z = 0 here
inline constexpr double kFovNearMm = 96.0;                                // field of view at the clearance distance
inline constexpr double kFovFarMm = 194.0;                                // field of view at the far end

// Sensor-frame z limits of the measurement range: near end (toward the sensor) is +105.
inline constexpr double kZNearMm = kStandoffCentreMm - kClearanceMm;   // +105
inline constexpr double kZFarMm = kStandoffCentreMm - kFarDistanceMm;  // -105

// Uncertain figure (not checked against a datasheet): points per profile.
inline constexpr std::size_t kPointsPerProfile = 1280;

// The FOV widens linearly with distance: the laser fan's apex lies behind the sensor face.
inline constexpr double kFovSlope = (kFovFarMm - kFovNearMm) / 2.0 / kRangeMm;  // half-width per mm
// Distance from the face to the virtual apex of the fan (negative: behind the face), about -15.7.
inline constexpr double kFanApexDistanceMm = kClearanceMm - (kFovNearMm / 2.0) / kFovSlope;
// The apex in sensor-frame z (about +310.7).
inline constexpr double kFanApexZMm = kStandoffCentreMm - kFanApexDistanceMm;

// Modelling choice (not datasheet): the camera sits beside the emitter on the sensor face, offset
// along +y by the triangulation baseline. It sees the laser plane obliquely, which is what makes
// parts of a sphere hide other parts (occlusion) depending on the side of the cut.
inline constexpr double kCameraBaselineMm = 110.0;
inline constexpr double kCameraYMm = kCameraBaselineMm;
inline constexpr double kCameraZMm = kStandoffCentreMm;  // on the reference face

// Resampled (uniform) profile grid: kPointsPerProfile bins spanning the far field of view, the
// widest extent any point can have. x of bin i = kUniformXStartMm + i * kUniformXStepMm.
inline constexpr double kUniformXStartMm = -kFovFarMm / 2.0;
inline constexpr double kUniformXStepMm = kFovFarMm / static_cast<double>(kPointsPerProfile - 1);

// Distance from the sensor face of a sensor-frame z.
constexpr double distance_from_face(double z_mm) {
  return kStandoffCentreMm - z_mm;
}
// Sensor-frame z at a distance from the face.
constexpr double z_at_distance(double distance_mm) {
  return kStandoffCentreMm - distance_mm;
}

// Whether z lies inside the measurement range (inclusive).
constexpr bool in_range(double z_mm) {
  return z_mm >= kZFarMm && z_mm <= kZNearMm;
}

// Half-width of the field of view at sensor-frame z (extrapolated linearly outside the range).
constexpr double fov_half_width_at(double z_mm) {
  return kFovNearMm / 2.0 + kFovSlope * (distance_from_face(z_mm) - kClearanceMm);
}
constexpr double fov_width_at(double z_mm) {
  return 2.0 * fov_half_width_at(z_mm);
}

// Whether (x, z) in the laser plane is measurable: inside the range and inside the fan.
constexpr bool in_measurement_area(double x_mm, double z_mm) {
  return in_range(z_mm) && (x_mm < 0 ? -x_mm : x_mm) <= fov_half_width_at(z_mm);
}

// x spacing of the emitter's rays at z when kPointsPerProfile rays span the fan.
constexpr double ray_spacing_at(double z_mm) {
  return fov_width_at(z_mm) / static_cast<double>(kPointsPerProfile - 1);
}

// Angle of the fan from its axis to its edge, radians (about 13.1 deg; the fan is about 26 deg).
inline double fan_half_angle_rad() {
  return std::atan(kFovSlope);
}

static_assert(kZNearMm == 105.0 && kZFarMm == -105.0);
static_assert(fov_width_at(kZNearMm) == kFovNearMm);
static_assert(fov_width_at(kZFarMm) > kFovFarMm - 1e-9 && fov_width_at(kZFarMm) < kFovFarMm + 1e-9);
static_assert(fov_half_width_at(kFanApexZMm) > -1e-9 && fov_half_width_at(kFanApexZMm) < 1e-9);

}  // namespace handeye::gocator::g2340
