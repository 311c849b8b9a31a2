file(GLOB geometry_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
nfdt_add_test(geometry SOURCES ${geometry_tests} LIBS nfdt_geometry nfdt_synth nfdt_io)
