# Numerics checked against an independent PyTorch reference (Debian's python3-torch).
set(_parity_args --edgevln $<TARGET_FILE:edgevln-cli> --gguf-py ${EDGEVLN_LLAMA_SOURCE_DIR}/gguf-py
                 --work ${CMAKE_BINARY_DIR}/test-tmp/parity)
foreach(preset parity-small parity-384)
  add_test(NAME vision_parity_${preset}
           COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/vision_parity.py
                   ${_parity_args} --preset ${preset})
endforeach()
add_test(NAME llm_parity
         COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/llm_parity.py ${_parity_args})
add_test(NAME local_heads_check
         COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/local_heads_check.py
                 ${_parity_args})
add_test(NAME resize_fixtures
         COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/resize_fixtures.py
                 ${CMAKE_BINARY_DIR}/test-tmp/resize-fixtures)
set_tests_properties(resize_fixtures PROPERTIES FIXTURES_SETUP resize_fixtures)
set_tests_properties(vision_parity_parity-small vision_parity_parity-384 llm_parity
                     local_heads_check resize_fixtures PROPERTIES LABELS parity)
# Conversion parity: random HF checkpoint -> edgevln convert -> PyTorch by HF names.
add_test(NAME convert_parity
         COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/convert_parity.py
                 ${_parity_args}
                 --vocab ${EDGEVLN_QWEN2_VOCAB})
set_tests_properties(convert_parity PROPERTIES LABELS parity)
