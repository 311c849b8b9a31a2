# The nfdt command-line tool as a user runs it (label "tool").
find_program(NFDT_BASH bash REQUIRED)
add_test(NAME tool_exit_codes
  COMMAND ${NFDT_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/exit_codes_test.sh
          $<TARGET_FILE:nfdt>)
set_tests_properties(tool_exit_codes PROPERTIES LABELS tool)
add_test(NAME tool_corrupt_inputs
  COMMAND ${NFDT_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/corrupt_inputs_test.sh
          $<TARGET_FILE:nfdt> ${CMAKE_SOURCE_DIR}/fuzz)
set_tests_properties(tool_corrupt_inputs PROPERTIES LABELS tool)
