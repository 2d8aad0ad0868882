edgevln_add_test(prune_tests
  cell-geometry-test.cpp
  voxel-pruner-test.cpp
  sim-pruning-test.cpp)
