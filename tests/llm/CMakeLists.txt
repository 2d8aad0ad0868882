edgevln_add_test(llm_tests language-model-test.cpp)
target_compile_definitions(llm_tests PRIVATE EDGEVLN_REFERENCE_MODEL="${PROJECT_SOURCE_DIR}/data/reference-model")
