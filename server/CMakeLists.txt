add_subdirectory(case)

# The code version written into result files: the project version and the git revision at
# configure time ("unknown" outside a git checkout, e.g. in a source tarball).
# A build without .git (a container's build context) passes -DDEM_GIT_REVISION=... instead.
if(NOT DEM_GIT_REVISION)
  execute_process(COMMAND git describe --always --dirty --abbrev=10
                  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                  OUTPUT_VARIABLE DEM_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE
                  ERROR_QUIET RESULT_VARIABLE git_result)
  if(NOT git_result EQUAL 0)
    set(DEM_GIT_REVISION "unknown")
  endif()
endif()
configure_file(include/dem/service/version.hpp.in
               ${CMAKE_CURRENT_BINARY_DIR}/generated/dem/service/version.hpp @ONLY)

find_package(CLI11 CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

# The service: jobs, executor, gRPC adapter. demd and demctl (for `run`) link it.
add_library(dem_service STATIC
  src/executor.cpp
  src/job_store.cpp
  src/job_runner.cpp
  src/slurm_backend.cpp
  src/sha256.cpp
  src/job_manager.cpp
  src/grpc_service.cpp
  src/server.cpp)
target_include_directories(dem_service PUBLIC include
                           PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(dem_service PUBLIC dem_case dem_proto dem_engine
                      PRIVATE dem_io SQLite::SQLite3 OpenSSL::Crypto spdlog::spdlog
                              gRPC::grpc++_reflection)

add_executable(demd src/demd_main.cpp)
target_link_libraries(demd PRIVATE dem_service CLI11::CLI11 spdlog::spdlog)
install(TARGETS demd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# dem-worker: runs one job on a compute node for the Slurm backend (docs/slurm.md).
add_executable(dem-worker src/worker_main.cpp)
target_link_libraries(dem-worker PRIVATE dem_service CLI11::CLI11 spdlog::spdlog)
install(TARGETS dem-worker RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
