target_sources(edgevln PRIVATE
  gpu-memory.cpp
  ina3221-sensor.cpp
  memory-usage.cpp
  nvml-sensor.cpp
  phase-stats.cpp
  phase-timer.cpp
  power-mode.cpp
  power-sampler.cpp
  rapl-sensor.cpp
  sensor-detect.cpp
  sysfs-file.cpp
  tegrastats-sensor.cpp)
# nvml-sensor.cpp dlopens libnvidia-ml.so.1 at run time.
target_link_libraries(edgevln PRIVATE ${CMAKE_DL_LIBS})
