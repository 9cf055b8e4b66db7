# Stress tests of numerical stability (issue 5, docs/stability.md): label `stress`. Each case
# either runs stably and passes its physical check, or is refused at validation (CaseError naming
# the field), or is stopped by the engine with a clear error (RunEnd::kFailed naming the step,
# time, grain and cause). The whole label takes well under a minute of one core (Release).
file(GLOB STRESS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(stress_tests ${STRESS_TEST_SOURCES})
target_link_libraries(stress_tests PRIVATE dem_engine dem_case GTest::gtest_main)
target_include_directories(stress_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/engine)
gtest_discover_tests(stress_tests PROPERTIES LABELS stress TIMEOUT 300 DISCOVERY_TIMEOUT 60)
