hivt_add_test(hivt_training_test
  SOURCES loss_test.cc trainer_test.cc
  DEPS hivt::training hivt::inspect hivt::common)
