edgevln_add_test(stop_tests head-test.cpp closed-loop-test.cpp)
