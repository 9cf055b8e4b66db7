# GoogleTest suites, one folder per part of the project. Labels: `unit` (fast), `physics`
# (engine physics against known answers), `integration` (server and client end to end),
# `stress` (numerical stability); `ctest -L LABEL` runs one set.
include(GoogleTest)
add_subdirectory(engine)
add_subdirectory(io)
add_subdirectory(case)
add_subdirectory(server)
add_subdirectory(slurm)
add_subdirectory(stress)
add_subdirectory(accuracy)
add_subdirectory(bench)
# The container image (label `container`): skipped unless DEM_CONTAINER_TEST=1, see README.
add_subdirectory(container)
