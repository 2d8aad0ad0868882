foreach(bench vision-throughput tap-cost driver-strategies batch-invariance image-ablation
    stop-head-cost
    frame-probe)
  add_executable(bench-${bench} ${bench}.cpp)
  target_include_directories(bench-${bench} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(bench-${bench} PRIVATE edgevln)
  set_target_properties(bench-${bench} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  edgevln_target_flags(bench-${bench})
endforeach()
