# Headless Blender tests of the add-on (label blender). The offline test needs
# only Blender and the add-on zip; the service test also runs nfdt-server and
# nfdt-client on the service tests' small model, which the fixture
# blender_test_model writes with nfdt_test_model (tests/service).
find_program(NFDT_BLENDER_EXECUTABLE blender REQUIRED)
set(blender_model ${CMAKE_CURRENT_BINARY_DIR}/test_model.nfdt)

set(blender_run ${NFDT_BLENDER_EXECUTABLE} -b --factory-startup
    --python-exit-code 1 --python ${CMAKE_CURRENT_SOURCE_DIR}/test_addon.py --
    --zip ${NFDT_ADDON_ZIP})
find_package(draco REQUIRED)
add_executable(nfdt_blender_draco_decode draco_decode.cc)
target_link_libraries(nfdt_blender_draco_decode PRIVATE draco::draco)
set(draco_args --draco-decode $<TARGET_FILE:nfdt_blender_draco_decode>)

# nfdt_blender_test(<name> <args...>): each test gets its own Blender user
# folders so the installed add-on never touches the developer's.
function(nfdt_blender_test name)
  set(home ${CMAKE_CURRENT_BINARY_DIR}/${name}_home)
  add_test(NAME ${name} COMMAND ${blender_run} ${ARGN})
  set_tests_properties(${name} PROPERTIES
    LABELS blender TIMEOUT 600
    ENVIRONMENT "BLENDER_USER_CONFIG=${home}/config;BLENDER_USER_SCRIPTS=${home}/scripts"
    # No token from the developer's environment; unset, not empty (an empty
    # NFDT_TOKEN makes nfdt-server refuse to start).
    ENVIRONMENT_MODIFICATION "NFDT_TOKEN=unset:"
    FAIL_REGULAR_EXPRESSION "Traceback|AssertionError")
endfunction()

nfdt_blender_test(blender_addon ${draco_args})
add_test(NAME blender_test_model
  COMMAND $<TARGET_FILE:nfdt_test_model> ${blender_model})
set_tests_properties(blender_test_model PROPERTIES
  LABELS blender FIXTURES_SETUP blender_model)
nfdt_blender_test(blender_addon_service
  --server $<TARGET_FILE:nfdt-server> --client $<TARGET_FILE:nfdt-client>
  --model ${blender_model}
  --default-model ${CMAKE_SOURCE_DIR}/models/default.nfdt
  --body ${NFDT_SHARED_DATA_DIR}/makehuman/makehuman_character.obj)
set_tests_properties(blender_addon_service PROPERTIES
  FIXTURES_REQUIRED blender_model)
