find_package(CLI11 CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)

# demctl: the command-line client. `run` embeds a server in process, so it links the service.
add_executable(demctl src/demctl.cpp src/progress.cpp)
target_link_libraries(demctl PRIVATE dem_service dem_case dem_proto CLI11::CLI11 spdlog::spdlog)
install(TARGETS demctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
