# Checks the support main's CI rule on ci_skip_probe (cmake -DPROBE=<binary> -DLOG=<file> -P):
# under CI=true its skipping test fails the binary and names the reason without the
# "[  SKIPPED ]" marker (ctest would count it as skipped), without CI the binary passes, and every
# skip is logged to $HIVT_TEST_SKIP_LOG.
# run_probe(rc text ENV <VAR=value|--unset=VAR>... [ARGS <probe argument>...]). The probe's
# deliberate skips never reach the skip log of the suite running this check (scripts/test.sh).
function(run_probe out_rc out_text)
  cmake_parse_arguments(RUN "" "" "ENV;ARGS" ${ARGN})
  execute_process(COMMAND ${CMAKE_COMMAND} -E env --unset=HIVT_TEST_SKIP_LOG ${RUN_ENV} ${PROBE}
                          ${RUN_ARGS}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE stdout ERROR_VARIABLE stderr)
  set(${out_rc} ${rc} PARENT_SCOPE)
  set(${out_text} "${stdout}${stderr}" PARENT_SCOPE)
endfunction()

file(REMOVE ${LOG})
run_probe(rc text ENV CI=true HIVT_TEST_SKIP_LOG=${LOG})
if(rc EQUAL 0)
  message(FATAL_ERROR "under CI=true a skipped test must fail the binary; it exited 0:\n${text}")
endif()
if(NOT text MATCHES "CiSkipProbe.SkipsForMissingData: skipped under CI=true[^\n]*probe data missing")
  message(FATAL_ERROR "the failure must name the skipped test and its reason:\n${text}")
endif()
if(text MATCHES "\\[  SKIPPED \\]")
  message(FATAL_ERROR "under CI=true the output must not read as a skip to ctest:\n${text}")
endif()
file(READ ${LOG} log)
if(NOT log MATCHES "ci_skip_probe\tCiSkipProbe.SkipsForMissingData\tprobe data missing")
  message(FATAL_ERROR "the skip must be logged to HIVT_TEST_SKIP_LOG, got:\n${log}")
endif()

run_probe(rc text ENV CI=TRUE ARGS --gtest_filter=CiSkipProbe.SkipsForMissingData)
if(rc EQUAL 0)
  message(FATAL_ERROR "CI=TRUE counts as CI too:\n${text}")
endif()

run_probe(rc text ENV CI=true ARGS --gtest_filter=CiSkipProbe.Passes)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "under CI=true a binary without skips passes:\n${text}")
endif()

run_probe(rc text ENV --unset=CI)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "without CI a skip is not a failure:\n${text}")
endif()
if(NOT text MATCHES "\\[  SKIPPED \\] CiSkipProbe.SkipsForMissingData")
  message(FATAL_ERROR "without CI a skip reads as gtest prints it:\n${text}")
endif()

run_probe(rc text ENV CI=false)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "CI=false is not CI:\n${text}")
endif()
