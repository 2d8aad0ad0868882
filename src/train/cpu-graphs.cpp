#include "train/cpu-graphs.h"

#include <edgevln/edgevln.h>

#include <algorithm>

#include "common/thread-count.h"
#include "ggml-cpu.h"

namespace edgevln::train {

CpuGraphs::CpuGraphs(int threads, int slots, std::string who) : who_(std::move(who)) {
  const int count = resolve_thread_count(threads);  // refused before the backend is held
  backend_ = ggml_backend_cpu_init();
  if (!backend_) throw Error(who_ + ": cannot initialise ggml's CPU backend");
  ggml_backend_cpu_set_n_threads(backend_, count);
  for (int i = 0; i < slots; ++i)
    allocators_.push_back(ggml_gallocr_new(ggml_backend_get_default_buffer_type(backend_)));
}

CpuGraphs::~CpuGraphs() {
  for (ggml_gallocr_t a : allocators_) ggml_gallocr_free(a);
  ggml_backend_free(backend_);
}

void CpuGraphs::allocate(int slot, ggml_cgraph* graph, const std::string& what) {
  if (!ggml_gallocr_alloc_graph(allocators_.at(static_cast<size_t>(slot)), graph))
    throw Error(who_ + ": cannot allocate " + what);
}

void CpuGraphs::compute(ggml_cgraph* graph) {
  if (ggml_backend_graph_compute(backend_, graph) != GGML_STATUS_SUCCESS)
    throw Error(who_ + ": ggml could not compute the graph");
}

}  // namespace edgevln::train
