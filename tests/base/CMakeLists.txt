nfdt_add_test(base SOURCES flags_test.cc files_test.cc host_memory_test.cc LIBS nfdt_base)
