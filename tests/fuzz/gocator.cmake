# The Gocator driver's parsers of bytes from the network: the data/health stream decoder and the
# control reply decoders. They link the pure codec only (no Asio), which builds with clang 14.
handeye_add_fuzzer(gocator_data_fuzzer
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/gocator_data_fuzzer.cpp
  LIBS handeye::gocator_codec)
handeye_add_fuzzer(gocator_control_fuzzer
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/gocator_control_fuzzer.cpp
  LIBS handeye::gocator_codec)
handeye_add_fuzzer(gocator_job_fuzzer
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/gocator_job_fuzzer.cpp
  LIBS handeye::gocator_codec)
