target_sources(edgevln PRIVATE
  agent-motion.cpp
  camera.cpp
  environment.cpp
  geodesic.cpp
  geometry.cpp
  house.cpp
  house-generator.cpp
  nav-grid.cpp
  png-writer.cpp
  polyline.cpp
  random-poses.cpp
  renderer.cpp
  scene.cpp
  shortest-path-follower.cpp
  surface-labels.cpp
  top-down-map.cpp)
