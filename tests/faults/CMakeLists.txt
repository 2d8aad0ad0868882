# kill -9 at random moments and a full disk, through the real executable (docs/evaluation.md,
# "Interruptions and a full disk"). faults_heavy: 20 kill trials of the three slow commands,
# which fault_tests runs fewer of; `ctest -L heavy` only, as the other long tests.
edgevln_add_test(fault_tests kill-test.cpp full-disk-test.cpp LABELS faults)
edgevln_add_test(faults_heavy kill-test.cpp LABELS faults heavy)
target_compile_definitions(faults_heavy PRIVATE EDGEVLN_FAULTS_HEAVY)
foreach(name fault_tests faults_heavy)
  target_compile_definitions(${name} PRIVATE EDGEVLN_CLI="$<TARGET_FILE:edgevln-cli>"
                                             EDGEVLN_REFERENCE_MODEL="${PROJECT_SOURCE_DIR}/data/reference-model")
  add_dependencies(${name} edgevln-cli)
  set_tests_properties(${name} PROPERTIES TIMEOUT 1200)
endforeach()
