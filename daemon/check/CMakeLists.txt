# The commissioning checks: a fixed acceptance sequence on the sensor and on the robot over the
# drivers, reported as pass/fail lines with what to change. Used by `handeye sensor|robot check`
# and by handeyed's sensor.check / robot.check.
add_library(handeye_check STATIC
  src/check_report.cpp
  src/sensor_check.cpp
  src/robot_check.cpp)
target_include_directories(handeye_check PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_check PUBLIC handeye::devices)
handeye_warnings(handeye_check)
add_library(handeye::check ALIAS handeye_check)
