edgevln_add_test(stop_tests head_test.cpp)
