# demd --executor slurm against a real one-node Slurm cluster on this machine (label `slurm`).
# The cluster is a ctest fixture: started before the tests (scripts/slurm_cluster.sh start),
# stopped after them even when they fail. Needs root; without it the tests skip themselves.
add_executable(slurm_tests slurm_test.cpp ../server/test_server.cpp)
target_link_libraries(slurm_tests PRIVATE dem_service dem_case dem_proto GTest::gtest_main)
target_compile_definitions(slurm_tests PRIVATE
  DEMD_PATH="$<TARGET_FILE:demd>"
  DEMCTL_PATH="$<TARGET_FILE:demctl>"
  DEM_WORKER_PATH="$<TARGET_FILE:dem-worker>"
  SLURM_CLUSTER_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/slurm_cluster.sh"
  EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
add_dependencies(slurm_tests demd demctl dem-worker)

add_test(NAME slurm_cluster_start
         COMMAND ${CMAKE_COMMAND} -E env ${PROJECT_SOURCE_DIR}/scripts/slurm_cluster.sh start-if-root)
add_test(NAME slurm_cluster_stop COMMAND ${PROJECT_SOURCE_DIR}/scripts/slurm_cluster.sh stop)
set_tests_properties(slurm_cluster_start PROPERTIES FIXTURES_SETUP slurm_cluster LABELS slurm
                     TIMEOUT 300)
set_tests_properties(slurm_cluster_stop PROPERTIES FIXTURES_CLEANUP slurm_cluster LABELS slurm
                     TIMEOUT 60)
gtest_discover_tests(slurm_tests PROPERTIES LABELS slurm TIMEOUT 300
                     FIXTURES_REQUIRED slurm_cluster)
