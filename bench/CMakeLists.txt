# dem-bench: engine throughput on a case (issue 4). It prints the SIMD level it was built with,
# so that every quoted number says what it measured.
add_executable(dem-bench dem_bench.cpp)
target_link_libraries(dem-bench PRIVATE dem_case dem_engine)
if(DEM_SIMD STREQUAL "native")
  set(DEM_BENCH_SIMD_LEVEL "native (-march=native)")
elseif(DEM_SIMD STREQUAL "dispatch")
  set(DEM_BENCH_SIMD_LEVEL "dispatch (engine for x86-64, x86-64-v3, x86-64-v4)")
elseif(DEM_SIMD STREQUAL "portable")
  set(DEM_BENCH_SIMD_LEVEL "portable (x86-64 baseline)")
else()
  set(DEM_BENCH_SIMD_LEVEL "${DEM_SIMD} (-march=${DEM_SIMD})")
endif()
target_compile_definitions(dem-bench PRIVATE
  DEM_BENCH_SIMD="${DEM_BENCH_SIMD_LEVEL}, ${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}, ${CMAKE_BUILD_TYPE}")
install(TARGETS dem-bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
