add_executable(nfdt_bench_nn bench_nn.cc)
target_link_libraries(nfdt_bench_nn PRIVATE nfdt_nn nfdt_geometry nfdt_base absl::strings absl::str_format)
# nfdt_bench_whole_body: the MakeHuman body (14k vertices) and a 124k split of
# it registered and transferred through the engine (Google Benchmark).
find_package(benchmark REQUIRED)
add_executable(nfdt_bench_whole_body whole_body_bench.cc)
target_link_libraries(nfdt_bench_whole_body PRIVATE nfdt_nn nfdt_io
  nfdt_geometry nfdt_base benchmark::benchmark absl::strings)
target_compile_definitions(nfdt_bench_whole_body PRIVATE
  NFDT_SHARED_DATA_DIR="${NFDT_SHARED_DATA_DIR}"
  NFDT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
