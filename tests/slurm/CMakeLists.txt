# A split evaluation on a one-node Slurm cluster started on loopback (munged, slurmctld,
# slurmd from Debian: scripts/install-deps.sh --slurm). Heavy: about 2-3 minutes of two cores.
add_test(NAME slurm_cluster
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm-cluster-test.sh $<TARGET_FILE:edgevln-cli>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/test-tmp/slurm-cluster)
set_tests_properties(slurm_cluster PROPERTIES LABELS "slurm;heavy" TIMEOUT 900 RUN_SERIAL TRUE)
