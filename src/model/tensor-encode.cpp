#include "model/tensor-encode.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cctype>

#include "ggml-cpu.h"

namespace edgevln::model {

ggml_type parse_ggml_type(const std::string& name, const std::string& what) {
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (int t = 0; t < GGML_TYPE_COUNT; ++t) {
    const auto type = static_cast<ggml_type>(t);
    const char* type_name = ggml_type_name(type);
    if (!type_name || ggml_blck_size(type) == 0 || ggml_type_size(type) == 0) continue;
    std::string candidate = type_name;
    std::transform(candidate.begin(), candidate.end(), candidate.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (candidate == lower) {
      if (t != GGML_TYPE_F32 && t != GGML_TYPE_F16 && t != GGML_TYPE_BF16 &&
          !ggml_get_type_traits_cpu(type)->from_float)
        break;
      return type;
    }
  }
  throw Error(what + ": unknown or unsupported ggml weight type '" + name +
              "' (expected e.g. f32, f16, bf16, q8_0, q4_0, iq4_nl, q2_k)");
}

bool is_float_type(ggml_type type) {
  return type == GGML_TYPE_F32 || type == GGML_TYPE_F16 || type == GGML_TYPE_BF16;
}

std::vector<uint8_t> encode_rows(ggml_type type, const float* rows, int64_t nrows,
                                 int64_t n_per_row, const float* imatrix) {
  if (n_per_row % ggml_blck_size(type) != 0)
    throw Error(std::string("cannot encode rows of ") + std::to_string(n_per_row) + " values as " +
                ggml_type_name(type) + ": the row length must be a multiple of " +
                std::to_string(ggml_blck_size(type)));
  if (ggml_quantize_requires_imatrix(type) && !imatrix)
    throw Error(std::string(ggml_type_name(type)) + " needs an importance matrix (--imatrix)");
  std::vector<uint8_t> out(ggml_row_size(type, n_per_row) * static_cast<size_t>(nrows));
  ggml_quantize_chunk(type, rows, out.data(), 0, nrows, n_per_row, imatrix);
  return out;
}

std::vector<float> decode_rows(ggml_type type, const void* data, int64_t nrows, int64_t n_per_row) {
  std::vector<float> out(static_cast<size_t>(nrows * n_per_row));
  const size_t row_bytes = ggml_row_size(type, n_per_row);
  const auto* traits = ggml_get_type_traits(type);
  if (type == GGML_TYPE_F32) {
    std::copy_n(static_cast<const float*>(data), out.size(), out.data());
    return out;
  }
  if (!traits->to_float)
    throw Error(std::string("cannot decode ") + ggml_type_name(type) + " rows to F32");
  for (int64_t r = 0; r < nrows; ++r)
    traits->to_float(static_cast<const uint8_t*>(data) + static_cast<size_t>(r) * row_bytes,
                     out.data() + r * n_per_row, n_per_row);
  return out;
}

}  // namespace edgevln::model
