#include "handeye/mock/rapid_num.h"

#include <algorithm>
#include <cmath>

namespace handeye::mock::rapid {
namespace {

float distance(const abb::FlangePose& a, const abb::FlangePose& b) {
  float sum = 0.0f;
  for (int i = 0; i < 3; ++i) {
    const float d = num(a.position_mm[i]) - num(b.position_mm[i]);
    sum += d * d;
  }
  return std::sqrt(sum);
}

float dot(const abb::FlangePose& a, const abb::FlangePose& b) {
  float sum = 0.0f;
  for (int i = 0; i < 4; ++i) sum += num(a.quaternion[i]) * num(b.quaternion[i]);
  return sum;
}

}  // namespace

abb::FlangePose as_num(const abb::FlangePose& pose) {
  abb::FlangePose out;
  for (int i = 0; i < 3; ++i) out.position_mm[i] = num(pose.position_mm[i]);
  for (int i = 0; i < 4; ++i) out.quaternion[i] = num(pose.quaternion[i]);
  return out;
}

float quaternion_norm(const abb::FlangePose& pose) {
  return std::sqrt(dot(pose, pose));
}

abb::FlangePose normalised(const abb::FlangePose& pose) {
  abb::FlangePose out = as_num(pose);
  const float n = quaternion_norm(pose);
  for (int i = 0; i < 4; ++i) out.quaternion[i] = num(pose.quaternion[i]) / n;
  return out;
}

bool in_box(const abb::Workspace& box, const abb::FlangePose& pose) {
  for (int i = 0; i < 3; ++i) {
    const float v = num(pose.position_mm[i]);
    if (v < num(box.min_mm[i]) || v > num(box.max_mm[i])) return false;
  }
  return true;
}

bool in_position(const abb::FlangePose& current, const abb::FlangePose& target) {
  if (!(distance(current, target) < kArriveMm)) return false;
  const float sign = dot(current, target) < 0.0f ? -1.0f : 1.0f;
  for (int i = 0; i < 4; ++i)
    if (!(std::abs(num(current.quaternion[i]) - sign * num(target.quaternion[i])) < kArriveQ)) return false;
  return true;
}

float planned_seconds(const abb::FlangePose& from, const abb::FlangePose& to, float speed_mm_s,
                      float orientation_speed_deg_s) {
  const float d = std::min(1.0f, std::abs(dot(from, to)));
  const float angle_deg = 2.0f * std::acos(d) * 180.0f / static_cast<float>(M_PI);
  return std::max(distance(from, to) / speed_mm_s, angle_deg / orientation_speed_deg_s);
}

}  // namespace handeye::mock::rapid
