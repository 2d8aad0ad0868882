# The regression corpus: every malformed file, request and flag of cases.tsv against the built
# edgevln, with the outcome each must get (tests/regression/make_corpus.py writes both).
add_test(NAME regression_corpus
         COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/run_corpus.py
                 --edgevln $<TARGET_FILE:edgevln-cli>
                 --gguf-py ${EDGEVLN_LLAMA_SOURCE_DIR}/gguf-py
                 --work ${CMAKE_BINARY_DIR}/test-tmp/regression-corpus)
set_tests_properties(regression_corpus PROPERTIES LABELS regression TIMEOUT 1200)
