target_sources(edgevln PRIVATE
  html-report.cpp
  run-reader.cpp
  svg-chart.cpp)
