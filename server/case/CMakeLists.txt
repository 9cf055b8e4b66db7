# Case files (TOML, JSON) and their validation into an engine Scene. Kept out of the server
# proper so that the client (demctl) can validate and read positions files without gRPC.
find_package(tomlplusplus CONFIG QUIET)
if(TARGET tomlplusplus::tomlplusplus)
  set(DEM_TOML_TARGET tomlplusplus::tomlplusplus)
else()
  # Older packagings ship only the pkg-config file.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(DEM_TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
  set(DEM_TOML_TARGET PkgConfig::DEM_TOMLPP)
endif()

add_library(dem_case STATIC
  src/case.cpp
  src/case_toml.cpp
  src/scene_from_case.cpp)
target_include_directories(dem_case PUBLIC include)
target_link_libraries(dem_case PUBLIC dem_proto dem_engine PRIVATE ${DEM_TOML_TARGET})
