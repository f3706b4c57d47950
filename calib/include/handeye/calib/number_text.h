#pragma once
// Numbers in the calibration's refusal reasons, warnings and summaries: fixed-point text, e.g.
// fixed_text(0.01234) == "0.012", since reasons quote figures an operator compares.
#include <fmt/format.h>

#include <string>

namespace handeye::calib {

inline std::string fixed_text(double v, int precision = 3) {
  return fmt::format("{:.{}f}", v, precision);
}

}  // namespace handeye::calib
