#include "stop/head-inputs.h"

namespace edgevln::stop {

void normalise(const float* x, const float* mean, const float* scale, int n, float* out) {
  for (int i = 0; i < n; ++i) out[i] = (x[i] - mean[i]) * scale[i];
}

void mean_of_rows(const float* const* rows, int count, int dim, float* out) {
  for (int d = 0; d < dim; ++d) out[d] = 0;
  for (int r = 0; r < count; ++r)
    for (int d = 0; d < dim; ++d) out[d] += rows[r][d];
  const float inv = 1.0f / static_cast<float>(count);
  for (int d = 0; d < dim; ++d) out[d] *= inv;
}

std::vector<float> instruction_embedding(const LanguageModel& llm, const std::string& instruction) {
  const auto tokens = llm.tokenize(instruction);
  const auto dim = static_cast<size_t>(llm.embedding_dim());
  std::vector<float> mean(dim, 0.0f);
  if (tokens.empty()) return mean;
  const std::vector<float> rows = llm.embed_tokens(tokens);
  std::vector<const float*> pointers;
  for (size_t t = 0; t < tokens.size(); ++t) pointers.push_back(rows.data() + t * dim);
  mean_of_rows(pointers.data(), static_cast<int>(pointers.size()), static_cast<int>(dim),
               mean.data());
  return mean;
}

}  // namespace edgevln::stop
