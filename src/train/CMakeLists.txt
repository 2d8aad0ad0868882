target_sources(edgevln PRIVATE
  reference-model.cpp
  rollout-recorder.cpp
  window-sequences.cpp)
