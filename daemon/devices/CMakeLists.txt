# The sensor and the robot as the daemon sees them (state, reconnection, the operations a run needs) over the two drivers, and DeviceOwner: the one holder of both with the exclusive-use guard.
add_library(handeye_devices STATIC
  src/devices.cpp
  src/gocator_sensor.cpp
  src/abb_robot.cpp
  src/device_owner.cpp)
target_include_directories(handeye_devices PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_devices PUBLIC handeye::io handeye::gocator handeye::abb)
handeye_warnings(handeye_devices)
add_library(handeye::devices ALIAS handeye_devices)
