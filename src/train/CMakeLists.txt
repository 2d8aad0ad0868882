target_sources(edgevln PRIVATE
  rollout-recorder.cpp
  window-sequences.cpp)
