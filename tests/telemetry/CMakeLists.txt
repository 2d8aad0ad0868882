edgevln_add_test(telemetry_tests
  gpu-memory-test.cpp
  ina3221-sensor-test.cpp
  memory-usage-test.cpp
  nvml-sensor-test.cpp
  phase-timer-test.cpp
  power-mode-test.cpp
  power-sampler-test.cpp
  rapl-sensor-test.cpp
  sensor-detect-test.cpp
  tegrastats-test.cpp
  LABELS telemetry)
