edgevln_add_test(cli_tests cli-test.cpp)
edgevln_add_test(stop_head_cli_tests stop-head-cli-test.cpp)
edgevln_add_test(train_vision_cli_tests train-vision-cli-test.cpp)
foreach(name cli_tests stop_head_cli_tests train_vision_cli_tests)
  target_compile_definitions(${name} PRIVATE EDGEVLN_CLI="$<TARGET_FILE:edgevln-cli>"
                                             EDGEVLN_REFERENCE_MODEL="${PROJECT_SOURCE_DIR}/data/reference-model"
                                             EDGEVLN_BENCH_EPISODE="${PROJECT_SOURCE_DIR}/data/bench-episode")
  add_dependencies(${name} edgevln-cli)
endforeach()
