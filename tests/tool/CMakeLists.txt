# The nfdt command-line tool as a user runs it (label "tool").
find_program(NFDT_BASH bash REQUIRED)
add_test(NAME tool_exit_codes
  COMMAND ${NFDT_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/exit_codes_test.sh
          $<TARGET_FILE:nfdt>)
set_tests_properties(tool_exit_codes PROPERTIES LABELS tool)
# A model never runs silently against another template (eval, render,
# transfer, transfer-rig --rig), and test worlds keep the training template.
add_test(NAME tool_template_check
  COMMAND ${NFDT_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/template_check_test.sh
          $<TARGET_FILE:nfdt> ${CMAKE_SOURCE_DIR}/models/default.nfdt)
set_tests_properties(tool_template_check PROPERTIES LABELS tool)
# Crafted and corrupt mesh files are refused quickly with the file named.
add_test(NAME tool_corrupt_inputs
  COMMAND ${NFDT_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/corrupt_inputs_test.sh
          $<TARGET_FILE:nfdt> ${CMAKE_SOURCE_DIR}/fuzz)
set_tests_properties(tool_corrupt_inputs PROPERTIES LABELS tool)
# A whole body (the MakeHuman character of ../shared/data): the head found,
# the lips part, the body below the head region untouched in every output.
add_test(NAME tool_whole_body
  COMMAND ${NFDT_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/whole_body_test.sh
          $<TARGET_FILE:nfdt> ${CMAKE_SOURCE_DIR}/models/default.nfdt
          ${NFDT_SHARED_DATA_DIR})
set_tests_properties(tool_whole_body PROPERTIES LABELS tool
  SKIP_RETURN_CODE 77)
