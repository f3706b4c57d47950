# handeye_sim_cell: the scene file, the truth check and the cell that joins the two mock devices
# (the scene and its renderer are the sensor model, sensor_model/).
add_library(handeye_sim_cell STATIC src/cell.cpp src/scene_file.cpp src/truth_check.cpp)
target_link_libraries(handeye_sim_cell PUBLIC handeye::sensor_model handeye::mock_abb handeye::mock_gocator
                                              handeye::json)
target_include_directories(handeye_sim_cell PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
handeye_warnings(handeye_sim_cell)
add_library(handeye::sim_cell ALIAS handeye_sim_cell)
