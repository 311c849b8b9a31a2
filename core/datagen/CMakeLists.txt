# nfdt_datagen: training data generation (paper Section 3.1): rigid alignment
# and delta transfer, the patch blendshape model of the template and its
# projection solver (Ceres), and the dataset shard writer/reader.
# BLAS: Debian's Ceres package names the ATLAS libraries of the machine that
# built it (libf77blas, libatlas) in Ceres::ceres, and its FindSuiteSparse asks
# FindBLAS, which prefers ATLAS when it is installed. Linked into an
# executable, ATLAS's single-threaded sgemm_ comes first in the symbol search
# and LibTorch's matrix products run on it instead of the system BLAS
# (libblas.so.3, OpenBLAS after deploy/install-deps.sh: the paper-size network
# 2.6-2.9x faster on one thread, core/nn/README.md). So: the generic
# libblas/liblapack, which Ceres is content with.
set(BLA_VENDOR Generic)
find_package(Ceres REQUIRED)
get_target_property(nfdt_ceres_links Ceres::ceres INTERFACE_LINK_LIBRARIES)
list(FILTER nfdt_ceres_links EXCLUDE REGEX "/lib(f77blas|atlas)\\.so$")
set_target_properties(Ceres::ceres PROPERTIES
  INTERFACE_LINK_LIBRARIES "${nfdt_ceres_links}")
find_package(nlohmann_json 3 REQUIRED)

set(NFDT_DATAGEN_SOURCES
  dataset.cc
  patch_model.cc
  pipeline.cc
  projection.cc
)
add_library(nfdt_datagen ${NFDT_DATAGEN_SOURCES})
# The database driver (pipeline.cc) reads meshes and rigs through nfdt_io.
target_link_libraries(nfdt_datagen
  PUBLIC nfdt_io nfdt_geometry nfdt_base absl::status absl::statusor
  PRIVATE Ceres::ceres nlohmann_json::nlohmann_json absl::strings
          absl::str_format)
