# Warning and sanitizer flags for EdgeVLN's own targets (never for llama.cpp's).
function(edgevln_target_flags target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wno-sign-conversion -Werror=return-type)
  if(EDGEVLN_WARNINGS_AS_ERRORS)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(EDGEVLN_SANITIZE)
    target_compile_options(${target} PRIVATE -g -fsanitize=address,undefined -fno-omit-frame-pointer
                                             -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
  # libFuzzer's coverage instrumentation on our code, so mutations follow its branches; the fuzz
  # targets add -fsanitize=fuzzer themselves (tests/fuzz), which brings libFuzzer's main.
  if(EDGEVLN_FUZZ)
    target_compile_options(${target} PRIVATE -g -fsanitize=fuzzer-no-link,address,undefined
                                             -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()
