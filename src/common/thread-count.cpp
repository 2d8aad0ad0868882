#include "common/thread-count.h"

#include <sched.h>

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
                ", expected 0 (every CPU this process may use) to " + std::to_string(kMaxThreads));
  if (requested > 0) return requested;
  int usable = 0;
#ifdef __linux__
  cpu_set_t mask;
  CPU_ZERO(&mask);
  if (sched_getaffinity(0, sizeof mask, &mask) == 0) usable = CPU_COUNT(&mask);
#endif
  if (usable <= 0) usable = static_cast<int>(std::thread::hardware_concurrency());
  return std::clamp(usable, 1, kMaxThreads);
}

}  // namespace edgevln
