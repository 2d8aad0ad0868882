edgevln_add_test(bench_tests bench-run-test.cpp LABELS bench)
