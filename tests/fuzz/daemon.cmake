# The daemon's parser of bytes from the control socket: the pure JSON-RPC layer, built on its own
# (no Asio, no drivers) so that clang's libFuzzer build needs only nlohmann_json.
handeye_add_fuzzer(daemon_rpc_fuzzer SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/daemon_rpc_fuzzer.cpp LIBS handeye_rpc_codec)
