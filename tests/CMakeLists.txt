# One test binary per layer (tests/<layer>/), GoogleTest + ctest.
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(nfdt_testing testing/shared_data.cc)
target_compile_definitions(nfdt_testing PUBLIC
  NFDT_SHARED_DATA_DIR="${NFDT_SHARED_DATA_DIR}"
  NFDT_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  NFDT_BINARY_DIR="${CMAKE_BINARY_DIR}")
target_link_libraries(nfdt_testing PUBLIC GTest::gtest GTest::gmock GTest::gtest_main absl::status absl::statusor)

# nfdt_add_test(<layer> SOURCES ... LIBS ...): builds nfdt_<layer>_test.
function(nfdt_add_test layer)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(nfdt_${layer}_test ${ARG_SOURCES})
  target_link_libraries(nfdt_${layer}_test PRIVATE nfdt_testing ${ARG_LIBS})
  gtest_discover_tests(nfdt_${layer}_test
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    DISCOVERY_TIMEOUT 120
    PROPERTIES LABELS ${layer})
endfunction()

add_subdirectory(base)
add_subdirectory(geometry)
add_subdirectory(io)
add_subdirectory(synth)
add_subdirectory(render)
add_subdirectory(datagen)
add_subdirectory(nn)
add_subdirectory(evaluation)
add_subdirectory(trainer)
add_subdirectory(tool)
add_subdirectory(deploy)
# The service and the Blender add-on are built with NFDT_BUILD_SERVICE.
if(NFDT_BUILD_SERVICE)
  add_subdirectory(service)
  add_subdirectory(blender)
endif()
