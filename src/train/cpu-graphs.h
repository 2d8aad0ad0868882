// ggml's CPU backend at a thread count with one allocator per graph slot: what the trainers
// compute their graphs on (a slot's memory is reused, or grown, by the next graph put in it).
#pragma once

#include <string>
#include <vector>

#include "ggml-alloc.h"
#include "ggml-backend.h"

namespace edgevln::train {

class CpuGraphs {
 public:
  // `threads` 0 = every core; `who` starts every error message.
  CpuGraphs(int threads, int slots, std::string who);
  ~CpuGraphs();
  CpuGraphs(const CpuGraphs&) = delete;
  CpuGraphs& operator=(const CpuGraphs&) = delete;

  // Throws "<who>: cannot allocate <what>".
  void allocate(int slot, ggml_cgraph* graph, const std::string& what);
  void compute(ggml_cgraph* graph);

 private:
  std::string who_;
  ggml_backend_t backend_ = nullptr;
  std::vector<ggml_gallocr_t> allocators_;
};

}  // namespace edgevln::train
