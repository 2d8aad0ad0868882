// The thread count every ggml computation of the library runs with (RuntimeOptions::threads,
// the trainers', quantize's): 0 means every CPU this thread may run on (its affinity mask, which
// taskset, cgroup cpusets and Slurm's CPU binding narrow; at most 512): more workers than CPUs
// would spin at ggml's barriers against each other. ggml's CPU backend holds at most
// GGML_MAX_N_THREADS (512) workers; more, or a negative count, is refused here rather than
// crashing or hanging inside it.
#pragma once

namespace edgevln {

constexpr int kMaxThreads = 512;

// Throws "--threads: found N, expected 0 (every CPU this process may use) to 512".
int resolve_thread_count(int requested);

}  // namespace edgevln
