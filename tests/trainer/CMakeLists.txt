nfdt_add_test(trainer SOURCES trainer_test.cc plot_test.cc LIBS nfdt_trainer nfdt_nn nfdt_datagen nfdt_io nfdt_geometry)
