# nfdt_bench_service: end-to-end fps, latency and bytes per frame of the
# service against the in-process engine.
add_executable(nfdt_bench_service service_bench.cc
  ${CMAKE_SOURCE_DIR}/tests/service/test_world.cc)
target_link_libraries(nfdt_bench_service PRIVATE nfdt_service nfdt_client
  nfdt_nn nfdt_base absl::str_format)

# nfdt_bench_load: many streams on many targets against a real nfdt-server
# process with the default model: batching on / off, and the soak.
add_executable(nfdt_bench_load load_bench.cc
  ${CMAKE_SOURCE_DIR}/tests/service/load.cc
  ${CMAKE_SOURCE_DIR}/tests/service/process.cc)
target_compile_definitions(nfdt_bench_load PRIVATE
  NFDT_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  NFDT_BINARY_DIR="${CMAKE_BINARY_DIR}")
target_link_libraries(nfdt_bench_load PRIVATE nfdt_client nfdt_synth
  nfdt_geometry nfdt_base absl::str_format absl::strings)
add_dependencies(nfdt_bench_load nfdt-server nfdt-client)
