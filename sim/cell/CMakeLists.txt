# handeye_sim_render: the scene and the Gocator 2340 profile renderer, pure geometry (Eigen and
# the sensor's geometry only), tested on its own in tests/sim.
add_library(handeye_sim_render STATIC src/profile_renderer.cpp)
target_include_directories(handeye_sim_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_sim_render PUBLIC Eigen3::Eigen handeye::gocator_codec)
handeye_warnings(handeye_sim_render)
add_library(handeye::sim_render ALIAS handeye_sim_render)

# handeye_sim_cell: the scene file, the truth check and the cell that joins the two mock devices.
add_library(handeye_sim_cell STATIC src/cell.cpp src/scene_file.cpp src/truth_check.cpp)
target_link_libraries(handeye_sim_cell PUBLIC handeye::sim_render handeye::mock_abb handeye::mock_gocator
                                              handeye::io)
handeye_warnings(handeye_sim_cell)
add_library(handeye::sim_cell ALIAS handeye_sim_cell)
