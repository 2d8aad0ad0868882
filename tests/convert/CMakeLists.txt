edgevln_add_test(convert_tests convert_test.cpp)

# Until `convert` and `quantize` are registered in the main CLI: a test-only executable with
# just these two subcommands, used by the parity test (tests/parity/convert_parity.py).
find_package(CLI11 REQUIRED)
add_executable(edgevln-convert-tool convert_tool_main.cpp ${PROJECT_SOURCE_DIR}/src/cli/cmd-convert.cpp
                                    ${PROJECT_SOURCE_DIR}/src/cli/cmd-quantize.cpp)
target_include_directories(edgevln-convert-tool PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(edgevln-convert-tool PRIVATE edgevln CLI11::CLI11)
edgevln_target_flags(edgevln-convert-tool)
