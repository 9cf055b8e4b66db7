# End-to-end tests: the real demd and demctl binaries, over loopback gRPC.
add_executable(server_integration_tests integration_test.cpp demctl_test.cpp durability_test.cpp
               security_test.cpp scale_test.cpp
               test_server.cpp)
target_link_libraries(server_integration_tests PRIVATE dem_service dem_case dem_proto
                      GTest::gtest_main)
if(TARGET hdf5::hdf5_cpp)
  target_link_libraries(server_integration_tests PRIVATE hdf5::hdf5_cpp hdf5::hdf5)
else()
  target_include_directories(server_integration_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(server_integration_tests PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
endif()
target_compile_definitions(server_integration_tests PRIVATE
  DEMD_PATH="$<TARGET_FILE:demd>"
  DEMCTL_PATH="$<TARGET_FILE:demctl>"
  EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
add_dependencies(server_integration_tests demd demctl)
gtest_discover_tests(server_integration_tests PROPERTIES LABELS integration TIMEOUT 300)

# The job manager and executor without the network; the job store's schema (sqlite3 itself
# writes a store of an older schema), retries of failed jobs, and the Slurm worker's events
# file without a cluster.
find_package(SQLite3 REQUIRED)
add_executable(service_unit_tests executor_test.cpp executor_state_test.cpp retry_test.cpp)
target_link_libraries(service_unit_tests PRIVATE dem_service SQLite::SQLite3 GTest::gtest_main)
target_compile_definitions(service_unit_tests PRIVATE
  EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
gtest_discover_tests(service_unit_tests PROPERTIES LABELS unit)

# The figures of a sweep, on a synthetic summary whose fit is known (python3-matplotlib).
add_test(NAME plot_sweep_recovers_a_known_line
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/plots/test_plot_sweep.py
                 ${PROJECT_SOURCE_DIR}/scripts/plot_sweep.py)
set_tests_properties(plot_sweep_recovers_a_known_line PROPERTIES LABELS unit)

# One table from a sweep's table, its extra angles and its reruns (docs/reproduction.md).
add_test(NAME merge_summaries_replaces_reruns
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/plots/test_merge_summaries.py
                 ${PROJECT_SOURCE_DIR}/scripts/merge_summaries.py)
set_tests_properties(merge_summaries_replaces_reruns PROPERTIES LABELS unit)
