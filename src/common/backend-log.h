// llama.cpp and ggml print a great deal while loading; EdgeVLN passes on only their errors
// unless EDGEVLN_VERBOSE=1.
#pragma once

namespace edgevln {

void install_backend_log_filter();

// While set, errors that ggml and llama.cpp log from this thread are dropped: a computation
// interrupted on request reports its abort as an error.
void quiet_backend_errors(bool quiet);

}  // namespace edgevln
