edgevln_add_test(quant_tests quant_test.cpp)
