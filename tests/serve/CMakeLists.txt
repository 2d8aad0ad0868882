find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SERVE_TEST_STB REQUIRED IMPORTED_TARGET stb)

edgevln_add_test(serve_tests streamvln-route-test.cpp native-api-test.cpp robustness-test.cpp
                 stop-head-route-test.cpp
                 LABELS serve)
target_link_libraries(serve_tests PRIVATE nlohmann_json::nlohmann_json PkgConfig::SERVE_TEST_STB)

edgevln_add_test(serve_soak_tests soak-test.cpp LABELS serve)
target_link_libraries(serve_soak_tests PRIVATE nlohmann_json::nlohmann_json
                                               PkgConfig::SERVE_TEST_STB)

# The long soak: minutes, so only with `ctest -L heavy`.
edgevln_add_test(serve_soak_heavy_tests soak-test.cpp LABELS serve heavy)
target_link_libraries(serve_soak_heavy_tests PRIVATE nlohmann_json::nlohmann_json
                                                     PkgConfig::SERVE_TEST_STB)
target_compile_definitions(serve_soak_heavy_tests PRIVATE EDGEVLN_SOAK_REQUESTS=5000)

edgevln_add_test(serve_cli_tests serve-cli-test.cpp LABELS serve)
target_compile_definitions(serve_cli_tests PRIVATE EDGEVLN_CLI="$<TARGET_FILE:edgevln-cli>")
add_dependencies(serve_cli_tests edgevln-cli)

# The real `edgevln serve` under concurrent sessions and dropped connections. Under the
# sanitizers the resident set is reported, not bounded (ASan's quarantine holds freed blocks).
set(_load_bound)
if(EDGEVLN_SANITIZE)
  set(_load_bound --rss-bound-mib=0)
endif()
add_test(NAME serve_load
         COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/load_test.py
                 --edgevln $<TARGET_FILE:edgevln-cli>
                 --model-dir ${PROJECT_SOURCE_DIR}/data/reference-model ${_load_bound})
set_tests_properties(serve_load PROPERTIES LABELS serve TIMEOUT 600)
