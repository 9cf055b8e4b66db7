# The DEM engine: no gRPC, no protobuf, no result files (those are sinks, in io/).
add_library(dem_engine STATIC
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
target_include_directories(dem_engine PUBLIC include PRIVATE src)
target_link_libraries(dem_engine PUBLIC Eigen3::Eigen Threads::Threads)
if(OpenMP_CXX_FOUND)
  target_link_libraries(dem_engine PUBLIC OpenMP::OpenMP_CXX)
endif()
target_compile_definitions(dem_engine PUBLIC EIGEN_DONT_PARALLELIZE)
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
target_compile_options(dem_engine PUBLIC $<$<COMPILE_LANGUAGE:CXX>:-fno-math-errno>
                                         $<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>
                                         $<$<COMPILE_LANGUAGE:CXX>:-fno-trapping-math>)

# Sinks fed by observers: the HDF5 result file.
add_subdirectory(io)
