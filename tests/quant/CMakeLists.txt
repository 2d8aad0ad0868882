edgevln_add_test(quant_tests quant-test.cpp)
