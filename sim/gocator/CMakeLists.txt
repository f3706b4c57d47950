# The mock Gocator 2340: control, data and health servers speaking the real protocol.
add_library(handeye_mock_gocator STATIC src/mock_gocator.cpp)
target_include_directories(handeye_mock_gocator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_mock_gocator PUBLIC handeye::gocator_codec handeye::driver_common)
handeye_warnings(handeye_mock_gocator)
add_library(handeye::mock_gocator ALIAS handeye_mock_gocator)
