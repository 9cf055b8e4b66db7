# Result sinks fed by observers: the HDF5 result file. Depends on the engine and HDF5 only
# (no protobuf: the case arrives as a JSON string).
add_library(dem_io STATIC src/result_writer.cpp src/checkpoint_file.cpp
  src/observables_writer.cpp src/observables_reader.cpp)
target_include_directories(dem_io PUBLIC include)
target_link_libraries(dem_io PUBLIC dem_engine)
if(TARGET hdf5::hdf5_cpp)
  target_link_libraries(dem_io PRIVATE hdf5::hdf5_cpp hdf5::hdf5)
else()
  target_include_directories(dem_io SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(dem_io PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
  target_compile_definitions(dem_io PRIVATE ${HDF5_DEFINITIONS})
endif()
set_target_properties(dem_io PROPERTIES POSITION_INDEPENDENT_CODE ON)
