# Integration tests of the service: the real nfdt-server and nfdt-client
# processes on 127.0.0.1 with a small real model file.
find_package(draco REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)

# The small retargeting world and its model, shared with tests/blender
# through nfdt_test_model (writes the model file).
add_library(nfdt_test_world test_world.cc)
target_link_libraries(nfdt_test_world PUBLIC nfdt_nn nfdt_geometry nfdt_base
  absl::status)
add_executable(nfdt_test_model make_test_model.cc)
target_link_libraries(nfdt_test_model PRIVATE nfdt_test_world)

nfdt_add_test(service
  SOURCES service_test.cc process.cc load.cc
  LIBS nfdt_test_world nfdt_service nfdt_client nfdt_nn nfdt_io nfdt_proto nfdt_base
       draco::draco gRPC::grpc++ absl::strings absl::str_format)
add_dependencies(nfdt_service_test nfdt-server nfdt-client)
