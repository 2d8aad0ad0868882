# One libFuzzer target per input format (fuzz-<name>.cpp), each calling the real reader.
# EDGEVLN_FUZZ=ON (clang): libFuzzer's own main, for `make fuzz` (scripts/fuzz.sh).
# Otherwise: replay-main.cpp runs every file of corpus/<name> through the target once, as the
# ctest fuzz_corpus_<name>, so every build's test run (make test, make asan) replays the seeds
# and the regression inputs.
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)

set(EDGEVLN_FUZZ_TARGETS
    gguf safetensors hf-config episodes ground-truth frame-directory image request stop-head
    stop-collection checkpoint)

set(_fuzz_binaries)
foreach(name IN LISTS EDGEVLN_FUZZ_TARGETS)
  set(target fuzz-${name})
  if(EDGEVLN_FUZZ)
    add_executable(${target} fuzz-${name}.cpp)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${target} fuzz-${name}.cpp replay-main.cpp)
    string(REPLACE "-" "_" test_name "fuzz_corpus_${name}")
    add_test(NAME ${test_name} COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(${test_name} PROPERTIES LABELS fuzz
                         ENVIRONMENT "TMPDIR=${CMAKE_BINARY_DIR}/test-tmp")
  endif()
  target_link_libraries(${target} PRIVATE edgevln nlohmann_json::nlohmann_json ZLIB::ZLIB)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/src
                                               ${CMAKE_CURRENT_SOURCE_DIR})
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  edgevln_target_flags(${target})
  list(APPEND _fuzz_binaries ${target})
endforeach()
add_custom_target(fuzz-targets DEPENDS ${_fuzz_binaries})

# Writes the generated seeds of corpus/ (tiny GGUF, safetensors, checkpoint, head and collection
# files, request bodies) with the project's own writers; not part of the test run, the files
# it wrote are checked in: `cmake --build build --target fuzz-make-seeds &&
# build/fuzz/fuzz-make-seeds tests/fuzz/corpus data`.
find_package(PkgConfig REQUIRED)
pkg_check_modules(FUZZ_STB REQUIRED IMPORTED_TARGET stb)
add_executable(fuzz-make-seeds EXCLUDE_FROM_ALL make-seeds.cpp)
target_link_libraries(fuzz-make-seeds PRIVATE edgevln nlohmann_json::nlohmann_json ZLIB::ZLIB
                                              PkgConfig::FUZZ_STB)
target_include_directories(fuzz-make-seeds PRIVATE ${PROJECT_SOURCE_DIR}/src
                                                   ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(fuzz-make-seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
edgevln_target_flags(fuzz-make-seeds)
