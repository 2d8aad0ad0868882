edgevln_add_test(stop_tests head_test.cpp closed_loop_test.cpp)
