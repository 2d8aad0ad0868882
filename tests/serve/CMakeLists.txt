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
