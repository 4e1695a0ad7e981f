# Deployment checks that need no Docker daemon (docs/deployment.md): the compose setup on
# loopback with real nginx and Prometheus, and the static checks of docker/ and deploy/.
# Debian's python3, whose python3-yaml the checks import (scripts/debian-packages.txt), rather
# than whichever interpreter comes first on PATH.
find_program(HIVT_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)

add_test(NAME deploy_load_balancer
         COMMAND ${HIVT_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/load_balancer_test.py
                 --server $<TARGET_FILE:hivt-server> --client $<TARGET_FILE:hivt-client>
                 --source-dir ${PROJECT_SOURCE_DIR})
# Polls end early; the timeout is for a loaded machine. RUN_SERIAL: its load and timing
# windows should not share two cores with other tests.
set_tests_properties(deploy_load_balancer PROPERTIES LABELS integration TIMEOUT 300
                     RUN_SERIAL TRUE)

add_test(NAME deploy_manifests
         COMMAND ${HIVT_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/manifests_test.py
                 --server $<TARGET_FILE:hivt-server> --client $<TARGET_FILE:hivt-client>
                 --source-dir ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy_manifests PROPERTIES LABELS unit TIMEOUT 120)

# Sessions through nginx and a reopen on the other replica after one dies, with the Python
# client (client/python) and its generated stubs on PYTHONPATH. RUN_SERIAL: its failover bound
# should not share two cores with other tests.
get_target_property(hivt_python_path hivt_python_stubs HIVT_PYTHONPATH)
add_test(NAME deploy_session_failover
         COMMAND ${HIVT_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/session_failover_test.py
                 --server $<TARGET_FILE:hivt-server> --client $<TARGET_FILE:hivt-client>
                 --source-dir ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy_session_failover PROPERTIES LABELS integration TIMEOUT 300
                     RUN_SERIAL TRUE ENVIRONMENT PYTHONPATH=${hivt_python_path})

# Region affinity: nginx-region-affinity.conf in front of two replicas with the bundled config
# (HiVT and the bundled OSM regions), driven with the generated stubs and client/python's
# scenario reader. RUN_SERIAL: HiVT on two replicas takes both cores.
add_test(NAME deploy_region_affinity
         COMMAND ${HIVT_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/region_affinity_test.py
                 --server $<TARGET_FILE:hivt-server> --client $<TARGET_FILE:hivt-client>
                 --source-dir ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy_region_affinity PROPERTIES LABELS integration TIMEOUT 300
                     RUN_SERIAL TRUE ENVIRONMENT PYTHONPATH=${hivt_python_path})
