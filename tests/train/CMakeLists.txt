# hivt_train_cli_test: the hivt-train binary (tools/train) end to end.
hivt_add_test(hivt_train_cli_test
  SOURCES train_cli_test.cc
  DEPS hivt::common)
add_dependencies(hivt_train_cli_test hivt-train)
target_compile_definitions(hivt_train_cli_test PRIVATE HIVT_TRAIN_BINARY="$<TARGET_FILE:hivt-train>")

# The split by log in scripts/ (splits.py, eval-accuracy.sh, accuracy_report.py): no build needed.
find_program(HIVT_PYTHON3 python3 REQUIRED)
add_test(NAME train_split_scripts
         COMMAND ${HIVT_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/split_scripts_test.py
                 --source-dir ${PROJECT_SOURCE_DIR})
set_tests_properties(train_split_scripts PROPERTIES LABELS unit TIMEOUT 120)
