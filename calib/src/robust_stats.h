#pragma once
// Small figures the calibration's sources share: the median of the robust scales, gates and
// outlier thresholds, and the largest of three per-axis values.
#include <algorithm>
#include <array>
#include <cstddef>
#include <vector>

namespace handeye::calib {

// The upper median (the middle element, or the upper of the two middle ones); 0 for no values.
inline double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

inline double max_of(const std::array<double, 3>& v) {
  return std::max({v[0], v[1], v[2]});
}

}  // namespace handeye::calib
