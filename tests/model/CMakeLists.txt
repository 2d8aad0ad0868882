edgevln_add_test(model_tests gguf-test.cpp)
