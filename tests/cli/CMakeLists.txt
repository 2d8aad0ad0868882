edgevln_add_test(cli_tests cli_test.cpp)
target_compile_definitions(cli_tests PRIVATE EDGEVLN_CLI="$<TARGET_FILE:edgevln-cli>"
                                             EDGEVLN_REFERENCE_MODEL="${PROJECT_SOURCE_DIR}/data/reference-model")
add_dependencies(cli_tests edgevln-cli)
