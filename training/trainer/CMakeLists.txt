# nfdt_trainer: the training loop over datasets (datagen's reader) driving the
# LibTorch-free learner of core/nn; CSV log and PNG plot through nfdt_io.
add_library(nfdt_trainer
  plot.cc
  trainer.cc
)
target_link_libraries(nfdt_trainer
  PUBLIC nfdt_nn nfdt_geometry nfdt_io nfdt_base absl::status absl::statusor
  PRIVATE nfdt_datagen nfdt_render absl::strings absl::str_format)
