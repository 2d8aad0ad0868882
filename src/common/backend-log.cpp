#include "common/backend-log.h"

#include <cstdio>
#include <cstdlib>
#include <mutex>

#include "ggml.h"
#include "llama.h"

namespace edgevln {

namespace {
thread_local bool quiet_errors = false;

void filtered_log(ggml_log_level level, const char* text, void* verbose) {
  if (verbose || (level == GGML_LOG_LEVEL_ERROR && !quiet_errors)) std::fputs(text, stderr);
}
}  // namespace

void quiet_backend_errors(bool quiet) {
  quiet_errors = quiet;
}

void install_backend_log_filter() {
  static std::once_flag once;
  std::call_once(once, [] {
    const char* env = std::getenv("EDGEVLN_VERBOSE");
    void* verbose = (env && env[0] == '1') ? reinterpret_cast<void*>(1) : nullptr;
    ggml_log_set(filtered_log, verbose);
    llama_log_set(filtered_log, verbose);
    llama_backend_init();
  });
}

}  // namespace edgevln
