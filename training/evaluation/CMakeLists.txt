# nfdt_evaluation: the evaluation harness behind `nfdt eval` and `nfdt render`:
# methods (delta, deformation transfer; others such as nfdt are passed in as
# functions), per-frame per-vertex errors, Table-1-style reports (Markdown,
# JSON) and heat-map renders of the worst and median frames.
find_package(nlohmann_json 3 REQUIRED)
add_library(nfdt_evaluation evaluation.cc comparison.cc)
target_link_libraries(nfdt_evaluation
  PUBLIC nfdt_datagen nfdt_geometry nfdt_io nfdt_render nfdt_base absl::status
         absl::statusor
  PRIVATE nlohmann_json::nlohmann_json absl::strings absl::str_format)
