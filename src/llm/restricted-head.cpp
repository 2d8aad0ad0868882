#include "llm/restricted-head.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <vector>

#include "ggml-cpu.h"
#include "ggml.h"
#include "model/gguf-file.h"

namespace edgevln {

namespace {
const TensorInfo* head_matrix(const GgufFile& file) {
  const TensorInfo* head = file.find_tensor("output.weight");
  return head ? head : file.find_tensor("token_embd.weight");
}
}  // namespace

bool RestrictedHead::can_compute(const GgufFile& file) {
  const TensorInfo* head = head_matrix(file);
  if (!head) return false;
  for (const char* extra : {"output.bias", "output.scale", "output.input_scale"})
    if (file.find_tensor(extra)) return false;
  const auto* traits = ggml_get_type_traits_cpu(head->type);
  return traits && traits->vec_dot;
}

RestrictedHead::RestrictedHead(const GgufFile& file, std::vector<int32_t> tokens, int n_embd,
                               int n_vocab)
    : tokens_(std::move(tokens)), n_embd_(n_embd), n_vocab_(n_vocab) {
  const TensorInfo* head = head_matrix(file);
  if (!head) throw Error(file.path() + ": no output.weight or token_embd.weight tensor");
  if (head->shape.size() != 2 || head->shape[0] != n_embd || head->shape[1] != n_vocab)
    throw Error(file.path() + ": tensor '" + head->name + "' has shape " +
                shape_string(head->shape) + ", expected [" + std::to_string(n_embd) + ", " +
                std::to_string(n_vocab) + "]");
  const auto* traits = ggml_get_type_traits_cpu(head->type);
  if (!traits || !traits->vec_dot)
    throw Error(file.path() + ": tensor '" + head->name + "' has type " +
                ggml_type_name(head->type) + ", which ggml-cpu cannot multiply");
  for (int32_t t : tokens_)
    if (t < 0 || t >= n_vocab)
      throw Error("restricted output head: token " + std::to_string(t) +
                  " is outside the vocabulary of " + std::to_string(n_vocab));
  const size_t row_bytes = ggml_row_size(head->type, n_embd);
  // Zero rows pad the matrix to a multiple of 16 rows, as the full head's 152,064 are: ggml-cpu
  // hands several hidden rows to llamafile's tinyBLAS only for such row counts, and its sums
  // are not the plain kernels' to the last bit.
  const size_t padded = (tokens_.size() + 15) / 16 * 16;
  ggml_init_params params{};
  params.mem_size = ggml_tensor_overhead() + row_bytes * padded + 64;
  weights_ctx_ = ggml_init(params);
  if (!weights_ctx_) throw Error("restricted output head: out of memory");
  weights_ = ggml_new_tensor_2d(weights_ctx_, head->type, n_embd, static_cast<int64_t>(padded));
  std::memset(weights_->data, 0, ggml_nbytes(weights_));
  for (size_t i = 0; i < tokens_.size(); ++i)
    file.read_tensor_bytes(*head, row_bytes * static_cast<uint64_t>(tokens_[i]), row_bytes,
                           static_cast<char*>(weights_->data) + row_bytes * i);
}

RestrictedHead::~RestrictedHead() {
  if (weights_ctx_) ggml_free(weights_ctx_);
}

void RestrictedHead::logits(const float* hidden, int rows, float* out) const {
  const size_t k = static_cast<size_t>(weights_->ne[1]);
  ggml_init_params params{};
  params.mem_size = 3 * ggml_tensor_overhead() + ggml_graph_overhead_custom(4, false) +
                    sizeof(float) * static_cast<size_t>(rows) * (n_embd_ + k) + 256;
  ggml_context* ctx = ggml_init(params);
  if (!ctx) throw Error("restricted output head: out of memory");
  ggml_tensor* h = ggml_new_tensor_2d(ctx, GGML_TYPE_F32, n_embd_, rows);
  std::memcpy(h->data, hidden, sizeof(float) * static_cast<size_t>(rows) * n_embd_);
  ggml_tensor* product = ggml_mul_mat(ctx, weights_, h);  // k x rows
  ggml_cgraph* graph = ggml_new_graph_custom(ctx, 4, false);
  ggml_build_forward_expand(graph, product);
  ggml_cplan plan = ggml_graph_plan(graph, 1, nullptr);
  std::vector<uint8_t> work(plan.work_size);  // the hidden rows in the weights' dot type
  plan.work_data = work.data();
  const ggml_status status = ggml_graph_compute(graph, &plan);
  if (status != GGML_STATUS_SUCCESS) {
    ggml_free(ctx);
    throw Error("restricted output head: ggml could not compute the logits");
  }
  const auto* values = static_cast<const float*>(product->data);
  for (int r = 0; r < rows; ++r) {
    float* row = out + static_cast<size_t>(r) * n_vocab_;
    std::fill(row, row + n_vocab_, -std::numeric_limits<float>::infinity());
    for (size_t i = 0; i < tokens_.size(); ++i)
      row[tokens_[i]] = values[static_cast<size_t>(r) * k + i];
  }
  ggml_free(ctx);
}

}  // namespace edgevln
