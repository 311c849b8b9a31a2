# nfdt_synth: the parametric synthetic face world (continuous face model,
# tessellations, subject database and evaluation set in memory). Geometry only;
# `nfdt synth` writes it to disk.
add_library(nfdt_synth
  body.cc
  face_model.cc
  head_skin.cc
  parts.cc
  production_head.cc
  tessellation.cc
  world.cc
)
target_link_libraries(nfdt_synth PUBLIC nfdt_geometry absl::status absl::statusor
  absl::strings)
