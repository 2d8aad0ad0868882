edgevln_add_test(common_tests sha256-test.cpp file-kind-test.cpp thread-count-test.cpp)
