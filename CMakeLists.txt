cmake_minimum_required(VERSION 3.25)
project(dem VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)

# SIMD level: the default build targets the build machine (as GROMACS does). The x86-64
# micro-architecture levels run on any machine of that level or later: portable is the x86-64
# baseline (SSE2: any x86-64 machine), x86-64-v3 adds AVX2 (Haswell / Zen 1 and later, nearly
# every machine in service), x86-64-v4 AVX-512. dispatch, what the container image uses, builds
# the engine for the baseline, x86-64-v3 and x86-64-v4 and lets the dynamic loader take the
# highest the machine runs (engine/CMakeLists.txt): one image, the machine's own speed
# (docs/performance.md measures each level). Every benchmark prints the level that ran.
set(DEM_SIMD "native" CACHE STRING
    "SIMD level: native, portable, x86-64-v2, x86-64-v3, x86-64-v4 or dispatch")
set_property(CACHE DEM_SIMD PROPERTY STRINGS native portable x86-64-v2 x86-64-v3 x86-64-v4 dispatch)
if(DEM_SIMD STREQUAL "native")
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-march=native>)
elseif(DEM_SIMD MATCHES "^x86-64-v[234]$")
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-march=${DEM_SIMD}>)
elseif(DEM_SIMD STREQUAL "dispatch")
  # Installed programs find the engine's libraries (and their glibc-hwcaps folders) beside them.
  set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
elseif(NOT DEM_SIMD STREQUAL "portable")
  message(FATAL_ERROR "DEM_SIMD=${DEM_SIMD}: expected native, portable, x86-64-v2, x86-64-v3, "
                      "x86-64-v4 or dispatch")
endif()
add_compile_options(-Wall -Wextra)
# The engine's eight-lane vectors (engine/src/lanes.hpp) are passed by value only between its
# own inline functions, never across a library boundary, so the ABI note on every such call
# below AVX-512 says nothing; clang prints it with each instantiation's whole backtrace, and in
# the portable (ThreadSanitizer) build of the kick's kernels that grew to gigabytes of output.
add_compile_options(-Wno-psabi)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(Threads REQUIRED)
find_package(OpenMP)

add_subdirectory(engine)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(bench)

include(CTest)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
