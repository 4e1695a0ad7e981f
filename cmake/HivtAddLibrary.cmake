# hivt_add_library(name SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...]):
# a static library hivt_<name> from an explicit source list, with the alias hivt::<name> so that
# a typo in a link line is a configure error. Includes are rooted at src/.
function(hivt_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(hivt_${name} STATIC ${ARG_SOURCES})
  add_library(hivt::${name} ALIAS hivt_${name})
  target_include_directories(hivt_${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(hivt_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  hivt_set_warnings(hivt_${name})
endfunction()

# hivt_add_test(name SOURCES ... DEPS ... [LABEL unit|integration|soak|gpu] [TIMEOUT s]
#               [COST n]): one gtest binary. A high COST makes ctest start its tests first, so a
# long test runs beside the others instead of after them.
function(hivt_add_test name)
  cmake_parse_arguments(ARG "" "LABEL;TIMEOUT;COST" "SOURCES;DEPS" ${ARGN})
  if(NOT ARG_LABEL)
    set(ARG_LABEL unit)
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  if(NOT ARG_COST)
    set(ARG_COST 0)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gmock GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
  hivt_set_warnings(${name})
  gtest_discover_tests(${name} PROPERTIES LABELS ${ARG_LABEL} TIMEOUT ${ARG_TIMEOUT}
                       COST ${ARG_COST} DISCOVERY_TIMEOUT 60)
endfunction()
