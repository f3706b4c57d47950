# The ABB robot driver. Two layers: a pure protocol codec (framing, formatting, parsing; no Asio,
# so it also builds with clang for the fuzzers) and the Asio client on top of it.
add_library(handeye_abb_protocol STATIC src/types.cpp src/protocol.cpp)
target_include_directories(handeye_abb_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_abb_protocol PUBLIC handeye::types)  # no Boost: the codec must not pull Asio in
handeye_warnings(handeye_abb_protocol)
add_library(handeye::abb_protocol ALIAS handeye_abb_protocol)

add_library(handeye_abb STATIC src/client.cpp)
target_link_libraries(handeye_abb PUBLIC handeye::abb_protocol handeye::driver_common)
handeye_warnings(handeye_abb)
add_library(handeye::abb ALIAS handeye_abb)
