# Benchmarks: Google Benchmark binaries or bench programs that print figures. Never run by ctest
# as timed tests; run them by hand (build/bench/*). One folder per part.
function(handeye_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  handeye_warnings(${name})
endfunction()
foreach(part calib gocator daemon)
  add_subdirectory(${part})
endforeach()
