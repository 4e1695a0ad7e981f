# Test binaries, one folder per library of src/ plus the end-to-end ones (support/: the test
# doubles and the main every binary links). A new folder is added to this list.
set(hivt_test_dirs
    client common deploy geo inspect integration map model proto scene server service serving soak
    support synth traffic train training)
hivt_add_subdirectories(${hivt_test_dirs})

# Every test binary of hivt_add_test runs with the support main (support/test_main.cc) in place
# of gtest_main: under CI=true a skipped test fails, so that a green CI run has run every check.
foreach(dir ${hivt_test_dirs})
  get_property(hivt_dir_targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(target ${hivt_dir_targets})
    get_target_property(hivt_target_libs ${target} LINK_LIBRARIES)
    if(hivt_target_libs AND "GTest::gtest_main" IN_LIST hivt_target_libs)
      list(TRANSFORM hivt_target_libs REPLACE "^GTest::gtest_main$" hivt::test_main)
      set_property(TARGET ${target} PROPERTY LINK_LIBRARIES ${hivt_target_libs})
    endif()
  endforeach()
endforeach()
