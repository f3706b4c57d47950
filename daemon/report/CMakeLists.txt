# The run report (report.html): SVG plots and the result in every format, from a result and its
# dataset. Text only: handeyed writes it after a run, `handeye report` on demand.
add_library(handeye_report STATIC
  src/run_report.cpp
  src/svg_plot.cpp)
target_include_directories(handeye_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(handeye_report PUBLIC handeye::records)
handeye_warnings(handeye_report)
add_library(handeye::report ALIAS handeye_report)
