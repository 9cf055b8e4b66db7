# Case files and their validation (server/case). Fast: label `unit`.
file(GLOB CASE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(case_tests ${CASE_TEST_SOURCES})
target_link_libraries(case_tests PRIVATE dem_case GTest::gtest_main)
# The examples are tested where they are, so a broken example fails the build's tests.
target_compile_definitions(case_tests PRIVATE DEM_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
gtest_discover_tests(case_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
