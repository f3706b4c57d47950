set(HANDEYE_TEST_LABELS tsan)
handeye_add_test(abb_protocol_test SOURCES protocol_test.cpp limits_test.cpp LIBS handeye::abb_protocol)
handeye_add_test(abb_client_test SOURCES client_test.cpp LIBS handeye::abb handeye::mock_abb)
handeye_add_test(abb_mock_wire_test SOURCES mock_wire_test.cpp LIBS handeye::mock_abb)
handeye_add_test(abb_rapid_num_test SOURCES rapid_num_test.cpp LIBS handeye::mock_abb)
# The RAPID module cannot run here; check what can be checked without a controller.
add_test(NAME abb_rapid_module_check
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rapid_module_check.sh ${PROJECT_SOURCE_DIR}/scripts/rapid/HandEyeServer.mod
                 ${PROJECT_SOURCE_DIR}/docs/robot-protocol.md)
add_test(NAME abb_rapid_module_check_catches_mistakes
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rapid_module_check_selftest.sh ${CMAKE_CURRENT_SOURCE_DIR}/rapid_module_check.sh
                 ${PROJECT_SOURCE_DIR}/scripts/rapid/HandEyeServer.mod ${PROJECT_SOURCE_DIR}/docs/robot-protocol.md)
handeye_add_test(abb_robot_cli_test SOURCES robot_cli_test.cpp LIBS handeye::mock_abb nlohmann_json::nlohmann_json)
target_compile_definitions(abb_robot_cli_test PRIVATE HANDEYE_CLI="$<TARGET_FILE:handeye>")
add_dependencies(abb_robot_cli_test handeye)
