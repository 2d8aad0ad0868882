# Adds llama.cpp/ggml as a subproject: static libraries only, no tools or tests.
if(NOT EXISTS "${EDGEVLN_LLAMA_SOURCE_DIR}/include/llama.h")
  message(FATAL_ERROR
    "No llama.cpp at EDGEVLN_LLAMA_SOURCE_DIR=${EDGEVLN_LLAMA_SOURCE_DIR}. "
    "Run scripts/fetch-llama.sh (the pinned bundle) or pass -DEDGEVLN_LLAMA_SOURCE_DIR=<your checkout>.")
endif()

set(BUILD_SHARED_LIBS OFF CACHE BOOL "" FORCE)
set(LLAMA_BUILD_COMMON OFF CACHE BOOL "" FORCE)
set(LLAMA_BUILD_TESTS OFF CACHE BOOL "" FORCE)
set(LLAMA_BUILD_TOOLS OFF CACHE BOOL "" FORCE)
set(LLAMA_BUILD_EXAMPLES OFF CACHE BOOL "" FORCE)
set(LLAMA_BUILD_SERVER OFF CACHE BOOL "" FORCE)
set(LLAMA_CURL OFF CACHE BOOL "" FORCE)
set(LLAMA_OPENSSL OFF CACHE BOOL "" FORCE)
set(GGML_CUDA ${EDGEVLN_CUDA} CACHE BOOL "" FORCE)
if(EDGEVLN_CUDA)
  set(CMAKE_CUDA_ARCHITECTURES "${EDGEVLN_CUDA_ARCHITECTURES}" CACHE STRING "" FORCE)
endif()

set(_edgevln_system "")
if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.25)
  set(_edgevln_system SYSTEM)
endif()
add_subdirectory("${EDGEVLN_LLAMA_SOURCE_DIR}" "${CMAKE_BINARY_DIR}/llama.cpp" EXCLUDE_FROM_ALL ${_edgevln_system})

set(EDGEVLN_QWEN2_VOCAB "${EDGEVLN_LLAMA_SOURCE_DIR}/models/ggml-vocab-qwen2.gguf")

# Two CPU features that a native x86 build would hand to ggml wherever the CPU has them, left
# out (EDGEVLN_GGML_ALL_NATIVE=ON keeps them):
# - AMX: its quantized matmul segfaults on Sapphire Rapids-class CPUs (llama.cpp issue #20824,
#   marked stale, no fix; seen here on the shipped Q4_0 model);
# - AVX512-FP16: ggml's F16 dot products then accumulate in F16 instead of F32 (simd-mappings.h),
#   about 1e-3 relative error in the vision tower's F16 matmuls, away from the PyTorch reference.
# Without them the matmuls take the AVX-512/AVX2 kernels, as on every other x86 machine.
if(GGML_NATIVE AND TARGET ggml-cpu AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$"
   AND NOT EDGEVLN_GGML_ALL_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag("-mno-amx-int8 -mno-avx512fp16" EDGEVLN_COMPILER_HAS_NO_AMX_FP16)
  if(EDGEVLN_COMPILER_HAS_NO_AMX_FP16)
    target_compile_options(ggml-cpu PRIVATE -mno-amx-tile -mno-amx-int8 -mno-amx-bf16
                                            -mno-avx512fp16)
  endif()
endif()
