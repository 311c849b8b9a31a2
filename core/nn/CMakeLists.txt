# nfdt_nn: the shape transformer, the model file and the inference engine.
# The only library that includes LibTorch; its public headers other than
# shape_transformer.h / torch_support.h (internal) are LibTorch-free.
find_package(Torch REQUIRED)

# The model file, its config and the identity prior, without LibTorch: what
# reads and writes .nfdt files (and the model-file fuzz target) links this
# alone.
add_library(nfdt_model_file
  identity_prior.cc
  model_config.cc
  model_file.cc
)
target_link_libraries(nfdt_model_file
  PUBLIC nfdt_geometry nfdt_base absl::status absl::statusor
  PRIVATE absl::strings absl::str_format)

add_library(nfdt_nn
  engine.cc
  learner.cc
  shape_transformer.cc
  torch_support.cc
)
target_link_libraries(nfdt_nn
  PUBLIC nfdt_model_file nfdt_geometry nfdt_base absl::status absl::statusor
  PRIVATE ${TORCH_LIBRARIES} absl::strings absl::str_format)
# LibTorch's headers trip -Wextra; they are system headers here.
target_include_directories(nfdt_nn SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
