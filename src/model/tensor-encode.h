// Converting F32 rows to any ggml weight type (and back), with the checks ggml asserts on
// turned into errors.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ggml.h"

namespace edgevln::model {

// Parses a ggml type name ("f16", "Q4_0", "iq4_nl", ...); throws naming `what` on failure.
ggml_type parse_ggml_type(const std::string& name, const std::string& what);
bool is_float_type(ggml_type type);

// Encodes nrows rows of n_per_row floats as `type`; `imatrix` (n_per_row values) may be null
// unless the type requires one.
std::vector<uint8_t> encode_rows(ggml_type type, const float* rows, int64_t nrows,
                                 int64_t n_per_row, const float* imatrix = nullptr);
// Decodes rows of `type` to F32.
std::vector<float> decode_rows(ggml_type type, const void* data, int64_t nrows, int64_t n_per_row);

}  // namespace edgevln::model
