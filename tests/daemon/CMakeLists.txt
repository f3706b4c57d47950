set(HANDEYE_TEST_LABELS tsan)
handeye_add_test(daemon_config_test SOURCES config_test.cpp LIBS handeye::run)
handeye_add_test(daemon_logging_test SOURCES logging_test.cpp LIBS handeye::io)
add_test(NAME cli_usage_errors COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_usage_test.sh
         $<TARGET_FILE:handeye> $<TARGET_FILE:handeyed> ${PROJECT_SOURCE_DIR}/config/handeyed.json)
handeye_add_test(daemon_device_owner_test SOURCES device_owner_test.cpp LIBS handeye::devices)
handeye_add_test(daemon_jsonrpc_test SOURCES jsonrpc_test.cpp LIBS handeye::rpc)
handeye_add_test(daemon_rpc_server_test SOURCES rpc_server_test.cpp LIBS handeye::rpc)
handeye_add_test(daemon_service_run_test SOURCES service_run_test.cpp LIBS handeye::service handeye::sim_cell)
handeye_add_test(daemon_handeyed_systemd_test SOURCES handeyed_systemd_test.cpp LIBS handeye::service)
add_dependencies(daemon_handeyed_systemd_test handeyed)
handeye_add_test(daemon_commissioning_check_test SOURCES commissioning_check_test.cpp
                 LIBS handeye::check handeye::run handeye::sim_cell)
