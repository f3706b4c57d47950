# JSON-RPC 2.0 over a Unix stream socket: the pure parser (jsonrpc, also linked by the fuzzer through handeye_rpc_codec), the method table, the server and the blocking client of the CLI.
add_library(handeye_rpc STATIC
  src/dispatch.cpp
  src/server.cpp
  src/client.cpp)
target_include_directories(handeye_rpc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_rpc PUBLIC handeye_rpc_codec handeye::io handeye::driver_common)
handeye_warnings(handeye_rpc)
add_library(handeye::rpc ALIAS handeye_rpc)

# The parser of bytes from the control socket alone (nlohmann_json only, no Asio): the libFuzzer
# build with clang links it.
add_library(handeye_rpc_codec STATIC src/jsonrpc.cpp)
target_include_directories(handeye_rpc_codec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_rpc_codec PUBLIC nlohmann_json::nlohmann_json)
handeye_warnings(handeye_rpc_codec)
