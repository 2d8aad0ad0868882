# The comparison of two machines' runs (scripts/arm-check.sh, bench/gpu-check.sh) on real runs
# of the shipped model, with the other machine's differences put in by hand.
add_test(NAME arm_compare_runs
         COMMAND ${EDGEVLN_REFERENCE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/compare_runs_test.py
                 --edgevln $<TARGET_FILE:edgevln-cli>
                 --compare ${CMAKE_CURRENT_SOURCE_DIR}/compare_runs.py
                 --frames ${PROJECT_SOURCE_DIR}/data/bench-episode
                 --model-dir ${PROJECT_SOURCE_DIR}/data/reference-model
                 --work ${CMAKE_BINARY_DIR}/test-tmp/arm-compare-runs)
set_tests_properties(arm_compare_runs PROPERTIES LABELS eval)
