edgevln_add_test(common_tests sha256_test.cpp)
