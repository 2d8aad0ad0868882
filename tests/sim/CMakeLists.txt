edgevln_add_test(sim_tests
  test-geodesic.cpp
  test-agent-motion.cpp
  test-renderer.cpp
  test-house-generator.cpp
  test-shortest-path-follower.cpp)
