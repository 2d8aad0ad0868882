edgevln_add_test(bench_tests bench-test.cpp LABELS bench)
target_compile_definitions(bench_tests PRIVATE EDGEVLN_BENCH_EPISODE="${PROJECT_SOURCE_DIR}/data/bench-episode")
