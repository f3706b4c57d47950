# handeye_sensor_model: the one model of what the Gocator 2340 sees of the scene (a sphere on a
# stem above a table), pure geometry (Eigen and the sensor's geometry from the Gocator codec). The
# planner's prediction of a plan's 1-sigma (daemon/run) and the simulated cell (sim/) both render
# profiles with it; tested on its own in tests/sim.
add_library(handeye_sensor_model STATIC src/profile_renderer.cpp)
target_include_directories(handeye_sensor_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_sensor_model PUBLIC Eigen3::Eigen handeye::gocator_codec)
handeye_warnings(handeye_sensor_model)
add_library(handeye::sensor_model ALIAS handeye_sensor_model)
