// The LLM's output head restricted to a few vocabulary rows. Constrained decoding reads five
// logits per row out of 152k; a tiny backbone spends most of its time in the full head.
// The rows are multiplied on ggml's CPU backend, held in the buffer type llama.cpp would give
// the head (its repacked layout where it repacks), so a logit is what llama.cpp's CPU head
// computes for that row, to the bit (docs/driver.md, "Restricted output head").
#pragma once

#include <cstdint>
#include <vector>

#include "ggml-backend.h"

namespace edgevln::model {
class GgufFile;
}

namespace edgevln::llm {

class RestrictedHead {
 public:
  // Whether the file's head is one matrix product (no bias or scale tensors) in a type
  // ggml-cpu multiplies; otherwise the full head must run.
  static bool can_compute(const model::GgufFile& file);
  // The rows `tokens` (in range: the caller checks) of the file's output matrix (output.weight,
  // else the tied token_embd); `repack` as RuntimeOptions::repack_weights.
  RestrictedHead(const model::GgufFile& file, std::vector<int32_t> tokens, int n_embd, int n_vocab,
                 bool repack);
  ~RestrictedHead();
  RestrictedHead(const RestrictedHead&) = delete;
  RestrictedHead& operator=(const RestrictedHead&) = delete;

  // Logits of `rows` final-norm hidden states (n_embd floats each) into `rows` full-vocabulary
  // rows: the chosen tokens' values, -infinity everywhere else.
  void logits(const float* hidden, int rows, float* out) const;

 private:
  void release();

  std::vector<int32_t> tokens_;
  int n_embd_ = 0, n_vocab_ = 0;
  ggml_backend_t cpu_ = nullptr;
  ggml_context* weights_ctx_ = nullptr;
  ggml_backend_buffer_t weights_buffer_ = nullptr;
  ggml_tensor* weights_ = nullptr;  // n_embd x (tokens padded to 16), the file's type
};

}  // namespace edgevln::llm
