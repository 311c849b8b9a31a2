nfdt_add_test(nn SOURCES nn_test.cc identity_prior_test.cc default_model_test.cc
  LIBS nfdt_nn nfdt_synth nfdt_datagen nfdt_geometry)
