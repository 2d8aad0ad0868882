target_sources(edgevln PRIVATE http-server.cpp metrics.cpp request-decoding.cpp
                               session-registry.cpp shared-backbone.cpp)

# cpp-httplib. Debian ships it split: declarations in httplib.h and the code in
# libcpp-httplib.so, built with OpenSSL/zlib/Brotli support, which changes class layouts, so
# its pkg-config flags must be used. Without that package, the upstream single header. Only
# `edgevln serve` uses it, none of the public API: an installed libedgevln does not ask for it.
pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET GLOBAL cpp-httplib)
if(HTTPLIB_FOUND)
  target_link_libraries(edgevln PUBLIC $<BUILD_INTERFACE:PkgConfig::HTTPLIB>)
else()
  find_path(EDGEVLN_HTTPLIB_INCLUDE_DIR httplib.h)
  if(NOT EDGEVLN_HTTPLIB_INCLUDE_DIR)
    message(FATAL_ERROR "cpp-httplib not found: install libcpp-httplib-dev "
                        "(scripts/install-deps.sh) or set EDGEVLN_HTTPLIB_INCLUDE_DIR")
  endif()
  target_include_directories(edgevln SYSTEM PUBLIC $<BUILD_INTERFACE:${EDGEVLN_HTTPLIB_INCLUDE_DIR}>)
endif()
