# Engine tests. Two executables so that ctest labels follow them:
#   engine_unit_tests     label `unit`    (fast: conversions, state files)
#   engine_physics_tests  label `physics` (the physics against known answers, docs/validation.md)
# `ninja engine_tests` builds both.
file(GLOB ENGINE_UNIT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit_*.cpp)
file(GLOB ENGINE_PHYSICS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/physics_*.cpp)

add_executable(engine_unit_tests ${ENGINE_UNIT_TEST_SOURCES})
target_link_libraries(engine_unit_tests PRIVATE dem_engine GTest::gtest_main)
# The neighbour list is the engine's own (engine/src): its unit test reads the private header.
target_include_directories(engine_unit_tests PRIVATE ${PROJECT_SOURCE_DIR}/engine/src)
gtest_discover_tests(engine_unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

add_executable(engine_physics_tests ${ENGINE_PHYSICS_TEST_SOURCES})
target_link_libraries(engine_physics_tests PRIVATE dem_engine GTest::gtest_main)
gtest_discover_tests(engine_physics_tests PROPERTIES LABELS physics TIMEOUT 300 DISCOVERY_TIMEOUT 60)
# Two threads asked for under a limit of one (OMP_THREAD_LIMIT is read at the program's start,
# so a run of its own): refused with a message. The test skips without the limit; here a skip
# is a failure.
add_test(NAME engine_refuses_threads_beyond_omp_thread_limit
         COMMAND engine_physics_tests --gtest_filter=Safety.MoreThreadsThanOpenMPsLimitAreRefused)
set_tests_properties(engine_refuses_threads_beyond_omp_thread_limit PROPERTIES
                     LABELS physics TIMEOUT 120 ENVIRONMENT OMP_THREAD_LIMIT=1
                     FAIL_REGULAR_EXPRESSION "SKIPPED")

add_custom_target(engine_tests DEPENDS engine_unit_tests engine_physics_tests)

# Checkpoint and resume, bit for bit, through the HDF5 checkpoint file (hence dem_io); the flow
# observer's outputs and the result file across a resume (flow_resume_test reads it: HDF5).
add_executable(engine_checkpoint_tests checkpoint_test.cpp flow_resume_test.cpp)
target_link_libraries(engine_checkpoint_tests PRIVATE dem_engine dem_io GTest::gtest_main)
if(TARGET hdf5::hdf5_cpp)
  target_link_libraries(engine_checkpoint_tests PRIVATE hdf5::hdf5_cpp hdf5::hdf5)
else()
  target_include_directories(engine_checkpoint_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(engine_checkpoint_tests PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
  target_compile_definitions(engine_checkpoint_tests PRIVATE ${HDF5_DEFINITIONS})
endif()
gtest_discover_tests(engine_checkpoint_tests PROPERTIES LABELS physics TIMEOUT 300 DISCOVERY_TIMEOUT 60)
add_dependencies(engine_tests engine_checkpoint_tests)
