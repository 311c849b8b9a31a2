# training/: libraries behind the offline tool (evaluation harness, trainer)
# and the tool `nfdt` itself. One cmd_*.cc per subcommand, compiled straight
# into the executable so their self-registration is kept by the linker.
add_subdirectory(evaluation)
add_subdirectory(trainer)

add_executable(nfdt
  tool/main.cc
  tool/cmd_datagen.cc
  tool/cmd_eval.cc
  tool/cmd_mesh.cc
  tool/cmd_render.cc
  tool/cmd_synth.cc
  tool/cmd_train.cc
  tool/cmd_transfer.cc
  tool/methods.cc
)
target_link_libraries(nfdt PRIVATE
  nfdt_base nfdt_geometry nfdt_io nfdt_synth nfdt_render nfdt_datagen nfdt_nn
  nfdt_evaluation nfdt_trainer)
