# Test binaries, one folder per library of src/ plus integration/.
file(GLOB hivt_test_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${hivt_test_dirs})
  if(EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# Every test binary of hivt_add_test runs with the support main (support/test_main.cc) in place
# of gtest_main: under CI=true a skipped test fails, so that a green CI run has run every check.
foreach(dir ${hivt_test_dirs})
  if(EXISTS ${dir}/CMakeLists.txt)
    get_property(hivt_dir_targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
    foreach(target ${hivt_dir_targets})
      get_target_property(hivt_target_libs ${target} LINK_LIBRARIES)
      if(hivt_target_libs AND "GTest::gtest_main" IN_LIST hivt_target_libs)
        list(TRANSFORM hivt_target_libs REPLACE "^GTest::gtest_main$" hivt::test_main)
        set_property(TARGET ${target} PROPERTY LINK_LIBRARIES ${hivt_target_libs})
      endif()
    endforeach()
  endif()
endforeach()
