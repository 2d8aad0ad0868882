target_sources(edgevln PRIVATE
  child-process.cpp
  measurement.cpp
  replay.cpp
  report.cpp
  summary.cpp
  sweep.cpp)
