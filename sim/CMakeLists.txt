# The simulated cell, shipped (`handeye sim`, scripts/demo) and used by the tests: a mock IRB 120
# controller (abb/) and a mock Gocator 2340 (gocator/) that speak the real wire protocols, and the
# cell (cell/) that joins them to one scene. It links the drivers' codecs, the sensor model
# (sensor_model/: the scene and what the sensor sees of it) and handeye::json (drivers/common: the
# scene file), nothing of the daemon.
add_subdirectory(abb)
add_subdirectory(gocator)
add_subdirectory(cell)
