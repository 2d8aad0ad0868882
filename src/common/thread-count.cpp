#include "common/thread-count.h"

#include <algorithm>
#include <string>
#include <thread>

#include "edgevln/edgevln.h"
#include "ggml.h"

namespace edgevln {

static_assert(kMaxThreads <= GGML_MAX_N_THREADS, "ggml holds fewer workers");

int resolve_thread_count(int requested) {
  if (requested < 0 || requested > kMaxThreads)
    throw Error("--threads: found " + std::to_string(requested) +
                ", expected 0 (every hardware thread) to " + std::to_string(kMaxThreads));
  if (requested > 0) return requested;
  return std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, kMaxThreads);
}

}  // namespace edgevln
