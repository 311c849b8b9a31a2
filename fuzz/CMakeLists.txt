# Fuzz targets for the readers and the Draco codec (fuzz/README.md).
#   NFDT_FUZZ=ON (clang): libFuzzer executables, sanitizers on the whole
#   build (configure a separate build folder for them).
#   Otherwise: each target links replay_main.cc and ctest runs it over its
#   seed corpus and its regression inputs (label "fuzz").
option(NFDT_FUZZ "Build libFuzzer targets (clang; sanitizers on everything)"
       OFF)

set(NFDT_FUZZ_TARGETS draco obj openmesh gltf pc2 model)
foreach(target ${NFDT_FUZZ_TARGETS})
  add_executable(nfdt_fuzz_${target} ${target}_fuzz.cc)
  if(target STREQUAL "model")
    # The model file's parser, without LibTorch (core/nn/CMakeLists.txt).
    target_link_libraries(nfdt_fuzz_${target} PRIVATE nfdt_model_file)
  else()
    target_link_libraries(nfdt_fuzz_${target} PRIVATE nfdt_io nfdt_base)
  endif()
  if(NFDT_FUZZ)
    target_link_options(nfdt_fuzz_${target} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(nfdt_fuzz_${target} PRIVATE replay_main.cc)
    if(NFDT_BUILD_TESTS)
      set(inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
      if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
        list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
      endif()
      add_test(NAME fuzz_replay_${target} COMMAND nfdt_fuzz_${target} ${inputs})
      set_tests_properties(fuzz_replay_${target} PROPERTIES LABELS fuzz)
    endif()
  endif()
endforeach()

if(NOT NFDT_FUZZ)
  find_package(draco REQUIRED)
  add_executable(nfdt_fuzz_make_seeds make_seeds.cc)
  target_link_libraries(nfdt_fuzz_make_seeds PRIVATE nfdt_io nfdt_model_file
                        nfdt_base draco::draco)
endif()
