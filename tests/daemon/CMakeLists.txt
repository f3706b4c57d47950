set(HANDEYE_TEST_LABELS tsan)
handeye_add_test(daemon_config_test SOURCES config_test.cpp run_store_test.cpp LIBS handeye::run)
handeye_add_test(daemon_logging_test SOURCES logging_test.cpp LIBS handeye::io)
handeye_add_test(daemon_run_report_test SOURCES run_report_test.cpp LIBS handeye::report)
add_test(NAME cli_usage_errors COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_usage_test.sh
         $<TARGET_FILE:handeye> $<TARGET_FILE:handeyed> ${PROJECT_SOURCE_DIR}/config/handeyed.json)
handeye_add_test(daemon_device_owner_test SOURCES device_owner_test.cpp LIBS handeye::devices)
handeye_add_test(daemon_jsonrpc_test SOURCES jsonrpc_test.cpp LIBS handeye::rpc)
handeye_add_test(daemon_rpc_server_test SOURCES rpc_server_test.cpp LIBS handeye::rpc)
handeye_add_test(daemon_service_run_test SOURCES service_run_test.cpp LIBS handeye::service handeye::sim_cell)
target_compile_definitions(daemon_service_run_test PRIVATE HANDEYE_CLI="$<TARGET_FILE:handeye>")
add_dependencies(daemon_service_run_test handeye)
handeye_add_test(daemon_handeyed_systemd_test SOURCES handeyed_systemd_test.cpp LIBS handeye::service)
add_dependencies(daemon_handeyed_systemd_test handeyed)
handeye_add_test(daemon_client_input_test SOURCES client_input_test.cpp LIBS handeye::service handeye::sim_cell)
add_dependencies(daemon_client_input_test handeye)
handeye_add_test(daemon_run_record_test SOURCES run_record_test.cpp LIBS handeye::service handeye::sim_cell)
handeye_add_test(daemon_service_stop_test SOURCES service_stop_test.cpp LIBS handeye::service handeye::sim_cell)
add_dependencies(daemon_service_stop_test handeyed)
handeye_add_test(daemon_commissioning_check_test SOURCES commissioning_check_test.cpp
                 LIBS handeye::check handeye::run handeye::sim_cell)
handeye_add_test(daemon_check_cli_test SOURCES check_cli_test.cpp LIBS handeye::sim_cell nlohmann_json::nlohmann_json)
target_compile_definitions(daemon_check_cli_test PRIVATE HANDEYE_CLI="$<TARGET_FILE:handeye>")
add_dependencies(daemon_check_cli_test handeye)
handeye_add_test(daemon_check_rpc_test SOURCES check_rpc_test.cpp LIBS handeye::service handeye::sim_cell)
# The run report in headless Chromium: no console message, and the screenshot shows the plots.
# Not in the sanitizer builds: the browser is what it tests (RunReport covers the code under them).
if(NOT HANDEYE_SANITIZE)
  add_test(NAME report_in_a_browser COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/report_browser_test.sh $<TARGET_FILE:handeye>
                                            ${PROJECT_SOURCE_DIR}/config/examples/small-dataset.json)
  set_tests_properties(report_in_a_browser PROPERTIES TIMEOUT 120)
endif()
# The run's decisions (retry, skip, cancel, a full disk) on scripted devices (fake_devices.h): no sockets.
handeye_add_test(daemon_calibration_run_test SOURCES calibration_run_test.cpp LIBS handeye::run)
