# nfdt_service: the gRPC retargeting service over the engine (callback API,
# dynamic batcher, limits, TLS and tokens); nfdt-server: its thin main().
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
# The Prometheus endpoint's HTTP server (Debian: libmicrohttpd-dev).
pkg_check_modules(MICROHTTPD REQUIRED IMPORTED_TARGET libmicrohttpd)

add_library(nfdt_service
  auth.cc
  executor.cc
  grpc_status.cc
  inference_worker.cc
  lifecycle.cc
  metrics.cc
  service.cc
  stream_reactor.cc
  targets.cc
  unary_handlers.cc
  wire.cc
)
target_link_libraries(nfdt_service
  PUBLIC nfdt_nn nfdt_geometry absl::status absl::statusor
  PRIVATE nfdt_proto nfdt_io nfdt_base gRPC::grpc++ gRPC::grpc++_reflection
          absl::strings absl::str_format PkgConfig::MICROHTTPD)

add_executable(nfdt-server main.cc)
target_link_libraries(nfdt-server PRIVATE nfdt_service nfdt_nn nfdt_base
  absl::strings)
