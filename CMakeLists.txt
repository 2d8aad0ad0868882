cmake_minimum_required(VERSION 3.18)
project(edgevln VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(EDGEVLN_CUDA "Build llama.cpp/ggml with the CUDA backend" OFF)
set(EDGEVLN_CUDA_ARCHITECTURES "87;80;86;89;90" CACHE STRING
    "CUDA architectures when EDGEVLN_CUDA=ON (87 = Jetson Orin; 80/86/89/90 = A100, RTX 30, RTX 40/L4, H100)")
set(EDGEVLN_LLAMA_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/third_party/llama.cpp" CACHE PATH
    "llama.cpp checkout to build against (default: the pinned bundle fetched by scripts/fetch-llama.sh)")
option(EDGEVLN_SANITIZE "Build EdgeVLN's own code with ASan+UBSan" OFF)
option(EDGEVLN_BUILD_TESTS "Build the test suite" ON)
option(EDGEVLN_BUILD_BENCH "Build the benchmarks" ON)
option(EDGEVLN_GGML_ALL_NATIVE "Let a native x86 build give ggml AMX and AVX512-FP16 (cmake/llama.cmake: why not)" OFF)

include(GNUInstallDirs)
include(cmake/llama.cmake)
include(cmake/warnings.cmake)

add_subdirectory(src)
include(cmake/install.cmake)
if(EDGEVLN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(EDGEVLN_BUILD_BENCH)
  add_subdirectory(bench)
endif()
