edgevln_add_test(eval_tests
  metrics-test.cpp
  episode-io-test.cpp
  episodes-and-eval-test.cpp
  frame-directory-test.cpp)
target_compile_definitions(eval_tests PRIVATE
                           EDGEVLN_BENCH_EPISODE="${PROJECT_SOURCE_DIR}/data/bench-episode")

# The Habitat bridge's client against the real server, with a frame directory standing in for
# Habitat (which does not run here).
add_test(NAME habitat_client
         COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/habitat_client_test.py
                 --edgevln $<TARGET_FILE:edgevln-cli>
                 --client ${PROJECT_SOURCE_DIR}/tools/habitat/habitat_client.py
                 --frames ${PROJECT_SOURCE_DIR}/data/bench-episode
                 --model-dir ${PROJECT_SOURCE_DIR}/data/reference-model
                 --work ${CMAKE_BINARY_DIR}/test-tmp/habitat-client)
set_tests_properties(habitat_client PROPERTIES LABELS eval)
