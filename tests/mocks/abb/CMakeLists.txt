# The mock IRC5 (robot protocol server over a simulated robot). Shipped: `handeye sim` uses it.
add_library(handeye_mock_abb STATIC src/abb_controller.cpp src/arm_model.cpp src/rapid_num.cpp)
target_include_directories(handeye_mock_abb PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_mock_abb PUBLIC handeye::abb handeye::driver_common)
handeye_warnings(handeye_mock_abb)
# GCC 12 at -O1 pairs Asio's awaitable frame operator new/delete wrongly (a false positive).
target_compile_options(handeye_mock_abb PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-mismatched-new-delete>)
add_library(handeye::mock_abb ALIAS handeye_mock_abb)
