edgevln_add_test(driver_tests protocol-test.cpp driver-test.cpp)
