#include "llm/restricted-head.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <vector>

#include "ggml-cpu.h"
#include "ggml.h"
#include "model/gguf-file.h"

namespace edgevln::llm {

namespace {

const model::TensorInfo* head_matrix(const model::GgufFile& file) {
  const model::TensorInfo* head = file.find_tensor("output.weight");
  return head ? head : file.find_tensor("token_embd.weight");
}

// The buffer type llama.cpp's loader picks for a CPU matrix: the first of the CPU device's
// extra types (the repacked layouts) that takes a product with it, else the plain one. Asked
// as the loader asks: a dummy buffer of that type under the weight, and supports_op.
ggml_backend_buffer_type_t head_buffer_type(ggml_tensor* weights, bool repack) {
  ggml_backend_dev_t cpu = ggml_backend_dev_by_type(GGML_BACKEND_DEVICE_TYPE_CPU);
  if (!cpu) throw Error("restricted output head: ggml has no CPU device");
  auto* get_extra =
      reinterpret_cast<ggml_backend_dev_get_extra_bufts_t>(ggml_backend_reg_get_proc_address(
          ggml_backend_dev_backend_reg(cpu), "ggml_backend_dev_get_extra_bufts"));
  if (repack && get_extra) {
    ggml_init_params params{};
    params.mem_size = 4 * ggml_tensor_overhead();
    params.no_alloc = true;
    ggml_context* ctx = ggml_init(params);
    if (!ctx) throw Error("restricted output head: out of memory");
    ggml_tensor* batch = ggml_new_tensor_2d(ctx, GGML_TYPE_F32, weights->ne[0], 512);
    ggml_tensor* product = ggml_mul_mat(ctx, weights, batch);
    ggml_backend_buffer_type_t chosen = nullptr;
    for (ggml_backend_buffer_type_t* extra = get_extra(cpu); extra && *extra && !chosen; ++extra) {
      weights->buffer = ggml_backend_buft_alloc_buffer(*extra, 0);
      if (ggml_backend_dev_supports_op(cpu, product)) chosen = *extra;
      ggml_backend_buffer_free(weights->buffer);
      weights->buffer = nullptr;
    }
    ggml_free(ctx);
    if (chosen) return chosen;
  }
  return ggml_backend_dev_buffer_type(cpu);
}

}  // namespace

bool RestrictedHead::can_compute(const model::GgufFile& file) {
  const model::TensorInfo* head = head_matrix(file);
  if (!head) return false;
  for (const char* extra : {"output.bias", "output.scale", "output.input_scale"})
    if (file.find_tensor(extra)) return false;
  const auto* traits = ggml_get_type_traits_cpu(head->type);
  return traits && traits->vec_dot;
}

RestrictedHead::RestrictedHead(const model::GgufFile& file, std::vector<int32_t> tokens, int n_embd,
                               int n_vocab, bool repack)
    : tokens_(std::move(tokens)), n_embd_(n_embd), n_vocab_(n_vocab) {
  const model::TensorInfo* head = head_matrix(file);
  if (!head) throw Error(file.path() + ": no output.weight or token_embd.weight tensor");
  if (head->shape.size() != 2 || head->shape[0] != n_embd || head->shape[1] != n_vocab)
    throw Error(file.path() + ": tensor '" + head->name + "' has shape " +
                model::shape_string(head->shape) + ", expected [" + std::to_string(n_embd) + ", " +
                std::to_string(n_vocab) + "]");
  // Zero rows pad the matrix to a multiple of 16 rows, as the full head's 152,064 are: ggml-cpu
  // hands several hidden rows to llamafile's tinyBLAS, and picks a repacked layout, only for
  // such row counts, and their sums are not the plain kernels' to the last bit.
  const size_t row_bytes = ggml_row_size(head->type, n_embd);
  const size_t padded = (tokens_.size() + 15) / 16 * 16;
  std::vector<uint8_t> rows(row_bytes * padded, 0);
  for (size_t i = 0; i < tokens_.size(); ++i)
    file.read_tensor_bytes(*head, row_bytes * static_cast<uint64_t>(tokens_[i]), row_bytes,
                           rows.data() + row_bytes * i);

  try {
    ggml_init_params params{};
    params.mem_size = ggml_tensor_overhead();
    params.no_alloc = true;
    weights_ctx_ = ggml_init(params);
    cpu_ = ggml_backend_cpu_init();
    if (!weights_ctx_ || !cpu_)
      throw Error("restricted output head: cannot set up ggml's CPU backend");
    ggml_backend_cpu_set_n_threads(cpu_, 1);
    weights_ = ggml_new_tensor_2d(weights_ctx_, head->type, n_embd, static_cast<int64_t>(padded));
    weights_buffer_ =
        ggml_backend_alloc_ctx_tensors_from_buft(weights_ctx_, head_buffer_type(weights_, repack));
    if (!weights_buffer_) throw Error("restricted output head: out of memory");
  } catch (...) {
    release();
    throw;
  }
  ggml_backend_tensor_set(weights_, rows.data(), 0, rows.size());  // repacks where chosen
}

RestrictedHead::~RestrictedHead() {
  release();
}

void RestrictedHead::release() {
  if (weights_buffer_) ggml_backend_buffer_free(weights_buffer_);
  if (weights_ctx_) ggml_free(weights_ctx_);
  if (cpu_) ggml_backend_free(cpu_);
  weights_buffer_ = nullptr;
  weights_ctx_ = nullptr;
  cpu_ = nullptr;
}

void RestrictedHead::logits(const float* hidden, int rows, float* out) const {
  const size_t k = static_cast<size_t>(weights_->ne[1]);
  ggml_init_params params{};
  params.mem_size = 2 * ggml_tensor_overhead() + ggml_graph_overhead_custom(4, false);
  params.no_alloc = true;
  ggml_context* ctx = ggml_init(params);
  if (!ctx) throw Error("restricted output head: out of memory");
  ggml_tensor* h = ggml_new_tensor_2d(ctx, GGML_TYPE_F32, n_embd_, rows);
  ggml_tensor* product = ggml_mul_mat(ctx, weights_, h);  // k x rows
  ggml_cgraph* graph = ggml_new_graph_custom(ctx, 4, false);
  ggml_build_forward_expand(graph, product);
  ggml_backend_buffer_t buffer = ggml_backend_alloc_ctx_tensors(ctx, cpu_);
  if (!buffer) {
    ggml_free(ctx);
    throw Error("restricted output head: out of memory");
  }
  ggml_backend_tensor_set(h, hidden, 0, ggml_nbytes(h));
  const ggml_status status = ggml_backend_graph_compute(cpu_, graph);
  std::vector<float> values(k * static_cast<size_t>(rows));
  if (status == GGML_STATUS_SUCCESS)
    ggml_backend_tensor_get(product, values.data(), 0, ggml_nbytes(product));
  ggml_backend_buffer_free(buffer);
  ggml_free(ctx);
  if (status != GGML_STATUS_SUCCESS)
    throw Error("restricted output head: ggml could not compute the logits");
  for (int r = 0; r < rows; ++r) {
    float* row = out + static_cast<size_t>(r) * n_vocab_;
    std::fill(row, row + n_vocab_, -std::numeric_limits<float>::infinity());
    for (size_t i = 0; i < tokens_.size(); ++i)
      row[tokens_[i]] = values[static_cast<size_t>(r) * k + i];
  }
}

}  // namespace edgevln::llm
