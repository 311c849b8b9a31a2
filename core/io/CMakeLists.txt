# nfdt_io: mesh, rig and frame I/O (own OBJ reader/writer, PLY/OFF/STL through
# OpenMesh, GLB/glTF through tinygltf, Draco, PC2 point caches), evaluation-set
# folders (nlohmann json) and PNG output (stb_image_write).
find_package(OpenMesh REQUIRED)
find_package(draco REQUIRED)
find_path(NFDT_TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_library(NFDT_STB_LIBRARY NAMES stb REQUIRED)
find_path(NFDT_STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)

set(NFDT_IO_SOURCES
  eval_set.cc
  read_limits.cc
  prompt_sheet.cc
  image_io.cc
  mesh_io.cc
  obj_format.cc
  point_cache.cc
  draco_codec.cc
  gltf_io.cc
  openmesh_io.cc
  openmesh_checks.cc
  tiny_gltf_impl.cc
)

add_library(nfdt_io ${NFDT_IO_SOURCES})
target_include_directories(nfdt_io SYSTEM PRIVATE ${NFDT_STB_INCLUDE_DIR}
                           ${NFDT_TINYGLTF_INCLUDE_DIR})
# tinygltf is compiled here (tiny_gltf_impl.cc says why), without image
# decoding, image writing or external image files.
target_compile_definitions(nfdt_io PRIVATE TINYGLTF_NO_STB_IMAGE
  TINYGLTF_NO_STB_IMAGE_WRITE TINYGLTF_NO_EXTERNAL_IMAGE)
target_link_libraries(nfdt_io
  PUBLIC nfdt_geometry absl::status absl::statusor
  PRIVATE nfdt_base OpenMeshCore draco::draco nlohmann_json::nlohmann_json
          ${NFDT_STB_LIBRARY} absl::strings absl::str_format)
