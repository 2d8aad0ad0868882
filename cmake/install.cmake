# `cmake --install BUILD --prefix P`: bin/edgevln, lib/libedgevln.a with the static llama/ggml
# libraries it links, include/edgevln/{edgevln,recorded-frames}.h, the CMake package EdgeVLN (EdgeVLN::edgevln)
# and lib/pkgconfig/edgevln.pc, and the shipped data in share/edgevln (docs/building.md).
include(CMakePackageConfigHelpers)

set(EDGEVLN_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/EdgeVLN")
set(EDGEVLN_INSTALL_DATADIR "${CMAKE_INSTALL_DATADIR}/edgevln")

# The build tree looks like an install prefix: bin/edgevln finds ../share/edgevln
# (cli/data-dir.h), a folder of links to the source data/'s model and episode and to the
# llama.cpp source's Qwen2 tokenizer. (Older build trees had one link to data/ there.)
set(_edgevln_build_data "${PROJECT_BINARY_DIR}/${EDGEVLN_INSTALL_DATADIR}")
if(IS_SYMLINK "${_edgevln_build_data}")
  file(REMOVE "${_edgevln_build_data}")
endif()
file(MAKE_DIRECTORY "${_edgevln_build_data}")
foreach(entry reference-model bench-episode)
  file(CREATE_LINK "${PROJECT_SOURCE_DIR}/data/${entry}" "${_edgevln_build_data}/${entry}" SYMBOLIC)
endforeach()
file(CREATE_LINK "${EDGEVLN_QWEN2_VOCAB}" "${_edgevln_build_data}/ggml-vocab-qwen2.gguf" SYMBOLIC)

# libedgevln is static: the llama.cpp/ggml targets it links (llama, ggml, ggml-base and the
# backends) are installed and exported beside it. Collected from the link properties, so
# whichever ggml backends the build has come along; in link order (each before what it needs).
function(_edgevln_visit_links target)
  get_target_property(direct ${target} LINK_LIBRARIES)
  get_target_property(interface ${target} INTERFACE_LINK_LIBRARIES)
  foreach(item IN LISTS direct interface)
    string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" item "${item}")
    if(NOT TARGET "${item}")
      # Imported in a subdirectory (OpenMP::OpenMP_C), a system library or a genex.
      set_property(GLOBAL APPEND PROPERTY _EDGEVLN_EXTERNAL "${item}")
      continue()
    endif()
    get_target_property(aliased ${item} ALIASED_TARGET)
    if(aliased)
      set(item ${aliased})
    endif()
    get_target_property(imported ${item} IMPORTED)
    get_property(visited GLOBAL PROPERTY _EDGEVLN_VISITED)
    if(imported OR item IN_LIST visited)
      continue()
    endif()
    set_property(GLOBAL APPEND PROPERTY _EDGEVLN_VISITED ${item})
    _edgevln_visit_links(${item})
    set_property(GLOBAL APPEND PROPERTY _EDGEVLN_POST_ORDER ${item})
  endforeach()
endfunction()
set_property(GLOBAL PROPERTY _EDGEVLN_VISITED edgevln)
set_property(GLOBAL PROPERTY _EDGEVLN_POST_ORDER "")
set_property(GLOBAL PROPERTY _EDGEVLN_EXTERNAL "")
_edgevln_visit_links(edgevln)
get_property(EDGEVLN_LLAMA_TARGETS GLOBAL PROPERTY _EDGEVLN_POST_ORDER)
list(REVERSE EDGEVLN_LLAMA_TARGETS)

# llama.cpp's headers are not installed (edgevln.h does not include them): its source-tree
# include directories hold for the build only, and its own install rules are not run
# (EXCLUDE_FROM_ALL), nor its PUBLIC_HEADER lists.
foreach(t IN LISTS EDGEVLN_LLAMA_TARGETS)
  set_target_properties(${t} PROPERTIES PUBLIC_HEADER "")
  get_target_property(dirs ${t} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT dirs)
    continue()
  endif()
  set(wrapped "")
  foreach(d IN LISTS dirs)
    if(IS_ABSOLUTE "${d}")
      list(APPEND wrapped "$<BUILD_INTERFACE:${d}>")
    else()
      list(APPEND wrapped "${d}")
    endif()
  endforeach()
  set_target_properties(${t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${wrapped}")
endforeach()

install(TARGETS edgevln-cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS edgevln ${EDGEVLN_LLAMA_TARGETS}
        EXPORT EdgeVLNTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${PROJECT_SOURCE_DIR}/include/edgevln/edgevln.h
              ${PROJECT_SOURCE_DIR}/include/edgevln/recorded-frames.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/edgevln)
install(EXPORT EdgeVLNTargets NAMESPACE EdgeVLN:: DESTINATION ${EDGEVLN_INSTALL_CMAKEDIR})

# What EdgeVLNConfig.cmake finds again for the exported link interface.
get_property(_edgevln_external GLOBAL PROPERTY _EDGEVLN_EXTERNAL)
set(EDGEVLN_PACKAGE_OPENMP OFF)
if(_edgevln_external MATCHES "OpenMP::")
  set(EDGEVLN_PACKAGE_OPENMP ON)
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/EdgeVLNConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/EdgeVLNConfig.cmake
                              INSTALL_DESTINATION ${EDGEVLN_INSTALL_CMAKEDIR}
                              PATH_VARS EDGEVLN_INSTALL_DATADIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/EdgeVLNConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/EdgeVLNConfig.cmake
              ${PROJECT_BINARY_DIR}/EdgeVLNConfigVersion.cmake
        DESTINATION ${EDGEVLN_INSTALL_CMAKEDIR})

# pkg-config: every static library in link order, then the system libraries they need.
set(EDGEVLN_PC_LIBS "-ledgevln")
foreach(t IN LISTS EDGEVLN_LLAMA_TARGETS)
  get_target_property(type ${t} TYPE)
  if(type STREQUAL "STATIC_LIBRARY")
    string(APPEND EDGEVLN_PC_LIBS " -l$<TARGET_FILE_BASE_NAME:${t}>")
  endif()
endforeach()
file(RELATIVE_PATH EDGEVLN_PC_PREFIX "/root/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/root")
string(REGEX REPLACE "/$" "" EDGEVLN_PC_PREFIX "${EDGEVLN_PC_PREFIX}")
set(EDGEVLN_PC_SYSTEM_LIBS "-pthread")
if(EDGEVLN_PACKAGE_OPENMP)
  string(APPEND EDGEVLN_PC_SYSTEM_LIBS " ${OpenMP_CXX_FLAGS}")
endif()
foreach(lib IN LISTS CMAKE_DL_LIBS)
  string(APPEND EDGEVLN_PC_SYSTEM_LIBS " -l${lib}")
endforeach()
string(APPEND EDGEVLN_PC_SYSTEM_LIBS " -lm")
configure_file(${PROJECT_SOURCE_DIR}/cmake/edgevln.pc.in ${PROJECT_BINARY_DIR}/edgevln.pc.in @ONLY)
file(GENERATE OUTPUT ${PROJECT_BINARY_DIR}/edgevln.pc INPUT ${PROJECT_BINARY_DIR}/edgevln.pc.in)
install(FILES ${PROJECT_BINARY_DIR}/edgevln.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

install(DIRECTORY ${PROJECT_SOURCE_DIR}/data/reference-model ${PROJECT_SOURCE_DIR}/data/bench-episode
        DESTINATION ${EDGEVLN_INSTALL_DATADIR})
install(FILES ${EDGEVLN_QWEN2_VOCAB} DESTINATION ${EDGEVLN_INSTALL_DATADIR})
