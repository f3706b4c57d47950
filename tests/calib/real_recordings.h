#pragma once
// The real recordings in tests/calib/data (README.md there says where they come from).
#ifndef HANDEYE_CALIB_TEST_DATA
#error "HANDEYE_CALIB_TEST_DATA must name tests/calib/data"
#endif

namespace handeye::calib::testing {

// A 12.7 mm ball seen from 10 poses by a line scanner on a real robot.
inline constexpr const char* kBall = HANDEYE_CALIB_TEST_DATA "/ball-12.7mm-10-poses.json";

}  // namespace handeye::calib::testing
