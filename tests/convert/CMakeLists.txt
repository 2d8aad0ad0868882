edgevln_add_test(convert_tests convert-test.cpp)
