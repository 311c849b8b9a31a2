file(GLOB synth_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
nfdt_add_test(synth SOURCES ${synth_tests} LIBS nfdt_synth nfdt_io)
