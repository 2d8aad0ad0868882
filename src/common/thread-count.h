// The thread count every ggml computation of the library runs with (RuntimeOptions::threads,
// the trainers', quantize's): 0 means every hardware thread (at most 512). ggml's CPU backend holds
// at most GGML_MAX_N_THREADS (512) workers; more, or a negative count, is refused here rather than
// crashing or hanging inside it.
#pragma once

namespace edgevln {

constexpr int kMaxThreads = 512;

// Throws "--threads: found N, expected 0 (every hardware thread) to 512".
int resolve_thread_count(int requested);

}  // namespace edgevln
