# nfdt_geometry: mesh model, normals, alignment, template fit, correspondence,
# delta and deformation transfer, error metrics. Eigen and abseil only.
add_library(nfdt_geometry
  mesh.cc
  aabb_tree.cc
  correspondence.cc
  motion_extension.cc
  laplacian.cc
  head_region.cc
  units.cc
  openings.cc
  opening_travel.cc
  shape_checks.cc
  surface_fit.cc
  delta_transfer.cc
  deformation_transfer.cc
  metrics.cc
  template_match.cc
)
target_link_libraries(nfdt_geometry PUBLIC nfdt_base Eigen3::Eigen
  absl::status absl::statusor absl::strings absl::str_format)
