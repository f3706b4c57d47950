# Files every other layer reads and writes: the configuration (read through handeye::json, drivers/common), crash-safe file writes and logging. No sockets, no devices and no calibration math: the JSON-RPC layer, the CLI and the tests use it without the daemon or Ceres.
add_library(handeye_io STATIC
  src/config.cpp
  src/logging.cpp
  src/atomic_file.cpp)
target_include_directories(handeye_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_io PUBLIC handeye::json handeye::abb_protocol handeye::driver_common spdlog::spdlog nlohmann_json::nlohmann_json)
handeye_warnings(handeye_io)
add_library(handeye::io ALIAS handeye_io)
