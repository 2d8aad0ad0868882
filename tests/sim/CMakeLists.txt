edgevln_add_test(sim_tests
  geodesic-test.cpp
  agent-motion-test.cpp
  renderer-test.cpp
  house-generator-test.cpp
  shortest-path-follower-test.cpp)
