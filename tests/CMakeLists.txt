find_package(GTest REQUIRED)

# edgevln_add_test(NAME source... [LABELS label...]): one GoogleTest binary, one ctest entry.
function(edgevln_add_test name)
  cmake_parse_arguments(ARG "" "" "LABELS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE edgevln GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE EDGEVLN_TEST_QWEN2_VOCAB="${EDGEVLN_QWEN2_VOCAB}")
  edgevln_target_flags(${name})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "EDGEVLN_TEST_TMP=${CMAKE_BINARY_DIR}/test-tmp"
                                          LABELS "${ARG_LABELS}")
endfunction()

# The Python tests' interpreter: Debian's python3-torch, python3-numpy and python3-pil install
# for /usr/bin/python3 only.
set(EDGEVLN_REFERENCE_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with torch, numpy and PIL")

foreach(domain common model vision llm driver prune stop sim eval telemetry bench quant convert serve train report cli parity install slurm regression arm)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${domain}/CMakeLists.txt)
    add_subdirectory(${domain})
  endif()
endforeach()

add_subdirectory(fuzz)
add_subdirectory(faults)
