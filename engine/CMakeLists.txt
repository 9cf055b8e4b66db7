# The DEM engine: no gRPC, no protobuf, no result files (those are sinks, in io/).
set(DEM_ENGINE_SOURCES
  src/build_info.cpp
  src/scene.cpp
  src/state_io.cpp
  src/initial_packing.cpp
  src/neighbor_list.cpp
  src/simulation.cpp
  src/checkpoint.cpp
  src/observables/volume.cpp
  src/observables/profiles.cpp
  src/observables/steady_state.cpp
  src/observables/regime.cpp
  src/observables/flow_observer.cpp)

# One build of the engine's sources as library NAME, of KIND (STATIC or SHARED).
function(dem_engine_library name kind)
  add_library(${name} ${kind} ${DEM_ENGINE_SOURCES})
  target_include_directories(${name} PUBLIC include PRIVATE src)
  target_link_libraries(${name} PUBLIC Eigen3::Eigen Threads::Threads)
  if(OpenMP_CXX_FOUND)
    target_link_libraries(${name} PUBLIC OpenMP::OpenMP_CXX)
  endif()
  target_compile_definitions(${name} PUBLIC EIGEN_DONT_PARALLELIZE)
  # sqrt without errno: otherwise every sqrt of a value the compiler cannot prove >= 0 keeps a
  # branch to the library call, and the contact loops cannot run in vector lanes. The engine
  # never reads errno.
  # No contraction of a * b + c into fused multiply-adds: the compiler contracts the vector body
  # of a loop and its scalar remainder differently, so a contact's force would depend on its
  # lane, that is on the neighbour list, and results on when the list was rebuilt.
  # No trapping math: the engine never enables or tests floating-point exceptions, and without
  # the promise to keep them the compiler may compute both sides of a select (a division or a
  # square root guarded by a test) in vector lanes. The same results bit for bit; scene a
  # 1.04-1.06x, scene c 1.03x (docs/performance.md).
  target_compile_options(${name} PUBLIC $<$<COMPILE_LANGUAGE:CXX>:-fno-math-errno>
                                        $<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>
                                        $<$<COMPILE_LANGUAGE:CXX>:-fno-trapping-math>)
endfunction()

if(NOT DEM_SIMD STREQUAL "dispatch")
  dem_engine_library(dem_engine STATIC)
else()
  # One image for every x86-64 machine that still runs the engine at the machine's own level:
  # the engine is a shared library built three times from the same sources, for the x86-64
  # baseline (what programs link and what any x86-64 loads) and for x86-64-v3 and x86-64-v4 in
  # the glibc-hwcaps subfolders beside it, where the dynamic loader (glibc 2.33 and later) takes
  # the highest level the CPU supports (`ld.so --help` lists them). The three give the same
  # results bit for bit (tests/bench/dispatch_test.sh), so only the speed depends on the CPU.
  # Inline functions stay each library's own (hidden, and bound inside it), so that a program's
  # baseline copy of a template the engine also instantiates cannot replace the engine's.
  # Eigen's static alignment is held at the baseline's 16 bytes: the public headers' types have
  # one layout whatever the level.
  set(dem_engine_levels "" x86-64-v3 x86-64-v4)
  foreach(level IN LISTS dem_engine_levels)
    if(level STREQUAL "")
      set(name dem_engine)
      set(folder ${CMAKE_BINARY_DIR}/lib)
      set(destination ${CMAKE_INSTALL_LIBDIR})
    else()
      string(REPLACE "-" "_" suffix ${level})
      set(name dem_engine_${suffix})
      set(folder ${CMAKE_BINARY_DIR}/lib/glibc-hwcaps/${level})
      set(destination ${CMAKE_INSTALL_LIBDIR}/glibc-hwcaps/${level})
    endif()
    dem_engine_library(${name} SHARED)
    if(NOT level STREQUAL "")
      target_compile_options(${name} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-march=${level}>)
    endif()
    set_target_properties(${name} PROPERTIES OUTPUT_NAME dem_engine VERSION ${PROJECT_VERSION}
      SOVERSION ${PROJECT_VERSION_MAJOR} LIBRARY_OUTPUT_DIRECTORY ${folder}
      VISIBILITY_INLINES_HIDDEN ON)
    target_compile_definitions(${name} PUBLIC EIGEN_MAX_STATIC_ALIGN_BYTES=16)
    target_link_options(${name} PRIVATE -Wl,-Bsymbolic-functions)
    install(TARGETS ${name} LIBRARY DESTINATION ${destination})
  endforeach()
  # Whatever links the engine gets all three.
  add_dependencies(dem_engine dem_engine_x86_64_v3 dem_engine_x86_64_v4)
endif()

# Sinks fed by observers: the HDF5 result file.
add_subdirectory(io)
