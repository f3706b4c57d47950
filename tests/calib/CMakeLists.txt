# Synthetic captures shared by the calibration tests, the benchmarks and the example generator.
add_library(handeye_calib_synthetic STATIC synthetic_cell.cpp)
target_include_directories(handeye_calib_synthetic PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(handeye_calib_synthetic PUBLIC handeye::calib)
handeye_warnings(handeye_calib_synthetic)

handeye_add_test(calib_circle_fit_test SOURCES circle_fit_test.cpp LIBS handeye::calib)
handeye_add_test(calib_sphere_arc_test SOURCES sphere_arc_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_centres_solver_test SOURCES centres_solver_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_bundle_solver_test SOURCES bundle_solver_test.cpp LIBS handeye_calib_synthetic)
target_include_directories(calib_bundle_solver_test PRIVATE ${PROJECT_SOURCE_DIR}/calib/src)
handeye_add_test(calib_observability_test SOURCES observability_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_calibration_test SOURCES calibration_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_trust_test SOURCES trust_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_verify_test SOURCES verify_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_robot_noise_test SOURCES robot_noise_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_plan_information_test SOURCES plan_information_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_dataset_json_test SOURCES dataset_json_test.cpp transform_formats_test.cpp LIBS handeye_calib_synthetic handeye::records)

# Writes a synthetic dataset as JSON: config/examples/small-dataset.json is made with
#   make_example_dataset config/examples/small-dataset.json
add_executable(make_example_dataset make_example_dataset.cpp)
target_link_libraries(make_example_dataset PRIVATE handeye_calib_synthetic handeye::records)
handeye_warnings(make_example_dataset)

add_test(NAME calib_solve_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/solve_cli_test.sh
         $<TARGET_FILE:handeye> $<TARGET_FILE:make_example_dataset> ${PROJECT_SOURCE_DIR}/config/examples/small-dataset.json)
set_tests_properties(calib_solve_cli PROPERTIES TIMEOUT 300)

# A real recording (tests/calib/data/README.md): the default solve's fit and claim.
handeye_add_test(calib_real_data_test SOURCES real_data_test.cpp LIBS handeye::calib handeye::records)
target_compile_definitions(calib_real_data_test PRIVATE HANDEYE_CALIB_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
handeye_add_test(calib_part_error_test SOURCES part_error_test.cpp LIBS handeye_calib_synthetic)
handeye_add_test(calib_optics_test SOURCES optics_test.cpp LIBS handeye::calib handeye::records)
target_compile_definitions(calib_optics_test PRIVATE HANDEYE_CALIB_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
