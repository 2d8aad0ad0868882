# libedgevln: one static library; each domain folder adds its own sources.
add_library(edgevln STATIC)
target_include_directories(edgevln PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                          $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
                                   PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(edgevln PUBLIC llama ggml)
edgevln_target_flags(edgevln)

find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
# nlohmann_json is header-only: an installed libedgevln.a needs nothing of it.
target_link_libraries(edgevln PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json> ZLIB::ZLIB
                                      Threads::Threads PkgConfig::STB)

add_subdirectory(common)
add_subdirectory(model)
add_subdirectory(vision)
add_subdirectory(llm)
add_subdirectory(driver)
foreach(domain prune stop sim eval telemetry bench quant convert serve train report)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${domain}/CMakeLists.txt)
    add_subdirectory(${domain})
  endif()
endforeach()

add_subdirectory(cli)
