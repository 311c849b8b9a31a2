# nfdt_base: status macros, hashing, files, parallel loops, progress, flags.
configure_file(version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/core/base/version.h @ONLY)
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
target_link_libraries(nfdt_base PUBLIC absl::status absl::statusor absl::strings
  absl::str_format Threads::Threads)
