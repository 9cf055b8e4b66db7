find_package(CLI11 CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)

# demctl: the command-line client. `run` embeds a server in process, so it links the service.
add_executable(demctl src/demctl.cpp src/client.cpp src/progress.cpp src/sweep.cpp
               src/plot.cpp)
target_link_libraries(demctl PRIVATE dem_service dem_case dem_io dem_proto CLI11::CLI11 spdlog::spdlog)
if(TARGET hdf5::hdf5_cpp)
  target_link_libraries(demctl PRIVATE hdf5::hdf5_cpp hdf5::hdf5)
else()
  target_include_directories(demctl SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(demctl PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
endif()
install(TARGETS demctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
target_compile_definitions(demctl PRIVATE
  DEM_SOURCE_SCRIPTS_DIR="${PROJECT_SOURCE_DIR}/scripts")
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/plot_result.py
                 ${PROJECT_SOURCE_DIR}/scripts/plot_profiles.py
                 ${PROJECT_SOURCE_DIR}/scripts/plot_sweep.py
        DESTINATION ${CMAKE_INSTALL_DATADIR}/dem)
