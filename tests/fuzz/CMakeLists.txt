# libFuzzer targets for every parser of bytes from the network (clang, preset `fuzz`).
# handeye_add_fuzzer(name SOURCES ... LIBS ...) builds build-fuzz/fuzz/<name>; its seed corpus is
# tests/fuzz/corpus/<name>/. scripts/fuzz runs each for a bounded time.
add_custom_target(handeye_fuzzers)
function(handeye_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  add_dependencies(handeye_fuzzers ${name})
endfunction()
foreach(part gocator abb daemon)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${part}.cmake)
endforeach()
