target_sources(edgevln PRIVATE
  baseline-agents.cpp
  driver-agent.cpp
  episode-generator.cpp
  episode-io.cpp
  evaluator.cpp
  frame-directory.cpp
  gzip-file.cpp
  instruction-generator.cpp
  metrics.cpp
  progress-bar.cpp
  recorder.cpp
  results.cpp
  shard.cpp)
