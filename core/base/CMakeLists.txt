# nfdt_base: status macros, hashing, files, parallel loops, progress, flags.
# Version and build id baked into model files and GetInfo: regenerated at
# every build from the commit the tree is at (cmake/version.cmake), not only
# when CMake configures.
set(NFDT_VERSION_HEADER
    ${CMAKE_CURRENT_BINARY_DIR}/generated/core/base/version.h)
add_custom_target(nfdt_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
          -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/version.h.in
          -DDST=${NFDT_VERSION_HEADER} -DVERSION=${PROJECT_VERSION}
          -P ${CMAKE_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${NFDT_VERSION_HEADER}
  COMMENT "nfdt build id"
  VERBATIM)
add_library(nfdt_base
  credentials.cc
  files.cc
  flags.cc
  hash.cc
  host_memory.cc
  parallel.cc
  progress.cc
)
target_include_directories(nfdt_base PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_dependencies(nfdt_base nfdt_version)
target_link_libraries(nfdt_base PUBLIC absl::status absl::statusor absl::strings
  absl::str_format Threads::Threads)
