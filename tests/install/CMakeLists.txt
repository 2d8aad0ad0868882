# The installed package: `cmake --install` into a temporary prefix, examples/ built against it
# with find_package and with pkg-config, and the installed edgevln finding its own data. Not in
# a sanitizer build: its libedgevln.a needs the sanitizer runtimes, which the package does not
# hand to the programs linking it.
if(NOT EDGEVLN_SANITIZE)
  add_test(NAME install_package
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install-test.sh
                   ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${CMAKE_COMMAND} ${CMAKE_GENERATOR}
                   ${CMAKE_CXX_COMPILER} ${PKG_CONFIG_EXECUTABLE})
  set_tests_properties(install_package PROPERTIES LABELS install TIMEOUT 900)
endif()
