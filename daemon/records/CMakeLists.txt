# A calibration's records: the dataset and result JSON (docs/dataset-format.md) to and from calib's
# structs, and the hand-eye X as the text a cell engineer pastes (RAPID, ROS, URDF, a matrix).
# The one daemon library besides run and report that links calib (and so Ceres): io and rpc below
# it stay free of the solver.
add_library(handeye_records STATIC
  src/dataset_json.cpp
  src/transform_formats.cpp)
target_include_directories(handeye_records PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_records PUBLIC handeye::io handeye::calib nlohmann_json::nlohmann_json)
handeye_warnings(handeye_records)
add_library(handeye::records ALIAS handeye_records)
