#include "handeye/sensor_model/profile_renderer.h"

#include "handeye/gocator/sensor_geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

namespace handeye::sensor_model {
namespace {

namespace g2340 = gocator::g2340;
using Eigen::Vector3d;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kEps = 1e-9;

struct Hit {
  double t = std::numeric_limits<double>::infinity();
  Surface surface = Surface::kNone;
  Vector3d normal = Vector3d::Zero();
};

// The scene moved into the sensor frame, where the rays are simple.
struct SensorScene {
  Vector3d sphere_center;
  double sphere_radius;
  Vector3d stem_base;  // on the table, below the sphere centre
  Vector3d stem_axis;  // unit, up
  double stem_length;  // table to sphere centre
  double stem_radius;
  Vector3d table_point;
  Vector3d table_normal;  // up
};

// First intersection of o + t d (t > t_min) with the sphere, from outside.
std::optional<double> intersect_sphere(const Vector3d& o, const Vector3d& d, const SensorScene& s, double t_min) {
  const Vector3d oc = o - s.sphere_center;
  const double a = d.squaredNorm();
  const double b = oc.dot(d);
  const double c = oc.squaredNorm() - s.sphere_radius * s.sphere_radius;
  const double disc = b * b - a * c;
  if (disc < 0) return std::nullopt;
  const double root = std::sqrt(disc);
  for (double t : {(-b - root) / a, (-b + root) / a}) {
    if (t > t_min) return t;
  }
  return std::nullopt;
}

// First intersection with the stem's side (its top is inside the sphere, its foot on the table).
std::optional<double> intersect_stem(const Vector3d& o, const Vector3d& d, const SensorScene& s, double t_min) {
  const Vector3d w = o - s.stem_base;
  const Vector3d d_perp = d - d.dot(s.stem_axis) * s.stem_axis;
  const Vector3d w_perp = w - w.dot(s.stem_axis) * s.stem_axis;
  const double a = d_perp.squaredNorm();
  if (a < kEps) return std::nullopt;  // ray along the axis
  const double b = d_perp.dot(w_perp);
  const double c = w_perp.squaredNorm() - s.stem_radius * s.stem_radius;
  const double disc = b * b - a * c;
  if (disc < 0) return std::nullopt;
  const double root = std::sqrt(disc);
  for (double t : {(-b - root) / a, (-b + root) / a}) {
    if (t <= t_min) continue;
    const double along = (w + t * d).dot(s.stem_axis);
    if (along >= 0.0 && along <= s.stem_length) return t;
  }
  return std::nullopt;
}

// The table is lit and seen from above only.
std::optional<double> intersect_table(const Vector3d& o, const Vector3d& d, const SensorScene& s, double t_min) {
  const double denom = s.table_normal.dot(d);
  if (std::abs(denom) < kEps) return std::nullopt;
  const double t = s.table_normal.dot(s.table_point - o) / denom;
  if (t > t_min) return t;
  return std::nullopt;
}

Hit cast(const Vector3d& o, const Vector3d& d, const SensorScene& s) {
  Hit hit;
  if (auto t = intersect_sphere(o, d, s, kEps); t && *t < hit.t) {
    hit = {*t, Surface::kSphere, ((o + *t * d) - s.sphere_center) / s.sphere_radius};
  }
  if (auto t = intersect_stem(o, d, s, kEps); t && *t < hit.t) {
    const Vector3d p = o + *t * d;
    const Vector3d radial = (p - s.stem_base) - (p - s.stem_base).dot(s.stem_axis) * s.stem_axis;
    hit = {*t, Surface::kStem, radial.normalized()};
  }
  if (s.table_normal.dot(o - s.table_point) > 0) {  // emitter above the table
    if (auto t = intersect_table(o, d, s, kEps); t && *t < hit.t) hit = {*t, Surface::kTable, s.table_normal};
  }
  return hit;
}

// Whether anything lies on the open segment from p to q.
bool segment_blocked(const Vector3d& p, const Vector3d& q, const SensorScene& s) {
  const Vector3d d = q - p;
  // Parameters in (t_min, 1): t_min keeps the surface the point lies on from blocking itself at
  // t = 0 while a segment that enters that surface right away (the back side) is still caught.
  constexpr double t_min = 1e-7;
  if (auto t = intersect_sphere(p, d, s, t_min); t && *t < 1.0) return true;
  if (auto t = intersect_stem(p, d, s, t_min); t && *t < 1.0) return true;
  if (auto t = intersect_table(p, d, s, t_min); t && *t < 1.0) return true;
  return false;
}

SensorScene to_sensor_frame(const Scene& scene, const Eigen::Isometry3d& base_to_sensor) {
  const Vector3d centre(scene.sphere.center_base_mm.data());
  const Vector3d up_base = Vector3d::UnitZ();
  SensorScene s;
  s.sphere_center = base_to_sensor * centre;
  s.sphere_radius = scene.sphere.radius_mm;
  s.stem_base = base_to_sensor * Vector3d(centre.x(), centre.y(), scene.table.top_z_mm);
  s.stem_axis = base_to_sensor.linear() * up_base;
  s.stem_length = std::max(0.0, centre.z() - scene.table.top_z_mm);
  s.stem_radius = scene.sphere.stem_radius_mm;
  s.table_point = s.stem_base;
  s.table_normal = s.stem_axis;
  return s;
}

// One laser ray's result, before resampling.
struct RayPoint {
  bool valid = false;  // lit, in range, seen by the camera
  double x = 0, z = 0;
  Surface surface = Surface::kNone;
  double grazing = 1.0;  // min(cos incidence, cos view)
};

// The emitter's rays are named by u, the x at which they cross the far end of the range: evenly
// spaced u are evenly spaced at every distance (the fan has one apex).
Vector3d ray_direction(double u) {
  return Vector3d(u, 0.0, g2340::kZFarMm - g2340::kFanApexZMm).normalized();
}

const Vector3d& apex() {
  static const Vector3d a(0.0, 0.0, g2340::kFanApexZMm);
  return a;
}

const Vector3d& camera() {
  static const Vector3d c(0.0, g2340::kCameraYMm, g2340::kCameraZMm);
  return c;
}

RayPoint trace(double u, const SensorScene& s) {
  const Vector3d dir = ray_direction(u);
  const Hit hit = cast(apex(), dir, s);
  if (hit.surface == Surface::kNone) return {};
  const Vector3d p = apex() + hit.t * dir;
  if (!g2340::in_range(p.z())) return {};
  const double cos_view = hit.normal.dot((camera() - p).normalized());
  const double cos_incidence = -hit.normal.dot(dir);
  if (cos_view <= 0.0 || cos_incidence <= 0.0) return {};
  if (segment_blocked(p, camera(), s)) return {};
  return {true, p.x(), p.z(), hit.surface, std::min(cos_view, cos_incidence)};
}

// x of the ray u's hit on one given surface (NaN if it misses that surface).
double hit_x_on(double u, Surface surface, const SensorScene& s) {
  const Vector3d dir = ray_direction(u);
  std::optional<double> t;
  switch (surface) {
    case Surface::kSphere:
      t = intersect_sphere(apex(), dir, s, kEps);
      break;
    case Surface::kStem:
      t = intersect_stem(apex(), dir, s, kEps);
      break;
    case Surface::kTable:
      t = intersect_table(apex(), dir, s, kEps);
      break;
    case Surface::kNone:
      break;
  }
  return t ? (apex() + *t * dir).x() : kNaN;
}

// The ray between u_a and u_b whose hit on `surface` lies at x. The hit's x is smooth and
// monotonic along one surface between two neighbouring rays, so regula falsi (Illinois variant)
// converges in a few steps; NaN-safe: a probe off the surface falls back to bisection.
double solve_ray_for_x(double x, double u_a, double x_a, double u_b, double x_b, Surface surface,
                       const SensorScene& s) {
  double f_a = x_a - x, f_b = x_b - x;
  if (f_a == 0.0) return u_a;
  if (f_b == 0.0) return u_b;
  int side = 0;
  for (int i = 0; i < 60; ++i) {
    double u_m = (f_a * u_b - f_b * u_a) / (f_a - f_b);
    if (!(u_m > std::min(u_a, u_b) && u_m < std::max(u_a, u_b))) u_m = 0.5 * (u_a + u_b);
    const double x_m = hit_x_on(u_m, surface, s);
    if (std::isnan(x_m)) return u_m;  // left the surface: the caller's check refuses the point
    const double f_m = x_m - x;
    if (std::abs(f_m) < 1e-9) return u_m;
    if ((f_m < 0) == (f_a < 0)) {
      u_a = u_m;
      f_a = f_m;
      if (side == -1) f_b *= 0.5;
      side = -1;
    } else {
      u_b = u_m;
      f_b = f_m;
      if (side == 1) f_a *= 0.5;
      side = 1;
    }
  }
  return (f_a * u_b - f_b * u_a) / (f_a - f_b);
}

double range_sigma(const SensorNoise& n, double z) {
  const double u = std::clamp((g2340::distance_from_face(z) - g2340::kClearanceMm) / g2340::kRangeMm, 0.0, 1.0);
  return n.range_sigma_near_mm + (n.range_sigma_far_mm - n.range_sigma_near_mm) * u;
}

}  // namespace

std::size_t SimProfile::valid_points() const {
  return static_cast<std::size_t>(std::count_if(z_mm.begin(), z_mm.end(), [](double z) { return !std::isnan(z); }));
}

Eigen::Isometry3d to_isometry(const Pose& pose) {
  Eigen::Quaterniond q(pose.quaternion[0], pose.quaternion[1], pose.quaternion[2], pose.quaternion[3]);
  q.normalize();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = q.toRotationMatrix();
  t.translation() = Vector3d(pose.position_mm.data());
  return t;
}

Pose to_rigid_pose(const Eigen::Isometry3d& transform) {
  Eigen::Quaterniond q(transform.linear());
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  const Vector3d t = transform.translation();
  return {{t.x(), t.y(), t.z()}, {q.w(), q.x(), q.y(), q.z()}};
}

Eigen::Isometry3d sensor_in_base(const Eigen::Isometry3d& flange_in_base, const Eigen::Isometry3d& hand_eye) {
  return flange_in_base * hand_eye;
}

SimProfile render_profile(const Scene& scene, const Eigen::Isometry3d& true_flange_in_base,
                          std::mt19937_64* noise_rng) {
  const Eigen::Isometry3d sensor = sensor_in_base(true_flange_in_base, to_isometry(scene.true_hand_eye));
  const SensorScene s = to_sensor_frame(scene, sensor.inverse());

  constexpr std::size_t n = g2340::kPointsPerProfile;
  std::vector<double> ray_u(n);
  std::vector<RayPoint> rays(n);
  for (std::size_t j = 0; j < n; ++j) {
    ray_u[j] = -g2340::kFovFarMm / 2.0 + g2340::kFovFarMm * static_cast<double>(j) / (n - 1);
    rays[j] = trace(ray_u[j], s);
  }

  SimProfile out;
  out.x_start_mm = g2340::kUniformXStartMm;
  out.x_step_mm = g2340::kUniformXStepMm;
  out.z_mm.assign(n, kNaN);
  out.surface.assign(n, Surface::kNone);
  std::vector<double> grazing(n, 1.0);
  std::vector<bool> edge(n, false);

  auto bin_x = [&](long i) { return out.x_start_mm + out.x_step_mm * static_cast<double>(i); };
  auto bin_of = [&](double x) { return (x - out.x_start_mm) / out.x_step_mm; };
  auto put = [&](long i, const RayPoint& point, bool at_edge) {
    if (i < 0 || i >= static_cast<long>(n)) return;
    const auto k = static_cast<std::size_t>(i);
    if (!g2340::in_measurement_area(bin_x(i), point.z)) return;
    if (!std::isnan(out.z_mm[k]) && out.z_mm[k] >= point.z) return;  // the nearer surface wins a bin
    out.z_mm[k] = point.z;
    out.surface[k] = point.surface;
    grazing[k] = point.grazing;
    edge[k] = at_edge;
  };
  // Resample as the sensor does, onto the uniform x grid; but exactly: the z of a bin between two
  // neighbouring rays that hit one surface is that surface's z at the bin's x, found by solving
  // for the ray through it (linear interpolation would bend short arcs by up to 10 um). A lone
  // hit, without such a neighbour, makes no point (the sensor's resampler needs two); the bins
  // next to a gap or a change of surface count as edges, where spikes appear.
  auto joined = [&](std::size_t a, std::size_t b) {
    return rays[a].valid && rays[b].valid && rays[a].surface == rays[b].surface;
  };
  for (std::size_t j = 0; j < n; ++j) {
    const RayPoint& a = rays[j];
    if (!a.valid) continue;
    const bool left_joined = j > 0 && joined(j - 1, j);
    const bool right_joined = j + 1 < n && joined(j, j + 1);
    const bool at_edge = !(left_joined && right_joined);
    if (!right_joined) continue;
    const RayPoint& b = rays[j + 1];
    const double lo = std::min(a.x, b.x), hi = std::max(a.x, b.x);
    for (long i = static_cast<long>(std::ceil(bin_of(lo))); i <= static_cast<long>(std::floor(bin_of(hi))); ++i) {
      const double u = solve_ray_for_x(bin_x(i), ray_u[j], a.x, ray_u[j + 1], b.x, a.surface, s);
      const RayPoint point = trace(u, s);
      if (!point.valid || point.surface != a.surface || std::abs(point.x - bin_x(i)) > 1e-6) continue;
      put(i, point, at_edge);
    }
  }

  if (noise_rng == nullptr || !scene.noise.enabled) return out;
  const SensorNoise& noise = scene.noise;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (std::size_t k = 0; k < n; ++k) {
    if (std::isnan(out.z_mm[k])) continue;
    const double g = grazing[k];
    double p_drop = noise.dropout_probability;
    if (g < noise.grazing_dropout_cos) p_drop = std::max(p_drop, 1.0 - g / noise.grazing_dropout_cos);
    if (uniform(*noise_rng) < p_drop) {
      out.z_mm[k] = kNaN;
      out.surface[k] = Surface::kNone;
      continue;
    }
    double p_spike = edge[k] ? noise.spike_probability : 0.0;
    if (g < noise.grazing_spike_cos) {
      p_spike = std::max(p_spike, noise.spike_probability * (1.0 - g / noise.grazing_spike_cos));
    }
    double z = out.z_mm[k] + range_sigma(noise, out.z_mm[k]) * gauss(*noise_rng);
    if (uniform(*noise_rng) < p_spike) {
      const double size = noise.spike_max_mm * (0.1 + 0.9 * uniform(*noise_rng));
      z += uniform(*noise_rng) < 0.5 ? -size : size;
    }
    const double x = out.x_start_mm + out.x_step_mm * static_cast<double>(k);
    if (!g2340::in_measurement_area(x, z)) {  // noise cannot put a point outside the range
      out.z_mm[k] = kNaN;
      out.surface[k] = Surface::kNone;
      continue;
    }
    out.z_mm[k] = z;
  }
  return out;
}

}  // namespace handeye::sensor_model
