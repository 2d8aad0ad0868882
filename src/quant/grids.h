// Fake-quantization grids: round F32 rows to a grid and back, so precision can be studied
// apart from the runtime (docs/quantization.md). Either a ggml type (quantize -> dequantize
// through ggml) or one of EdgeVLN's definitions: int8, int4, nf4, int2.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "ggml.h"

namespace edgevln::quant {

enum class GridKind { Ggml, Int8, Int4, Nf4, Int2 };

struct Grid {
  GridKind kind = GridKind::Int8;
  ggml_type ggml = GGML_TYPE_COUNT;  // for GridKind::Ggml
  std::string name() const;
  int64_t group_size() const;  // values sharing one scale (0 = the whole row)
};

inline constexpr int64_t kInt4Group = 128;
inline constexpr int64_t kInt2Group = 64;
inline constexpr int64_t kNf4Block = 64;

// QLoRA's NormalFloat-4 code book (bitsandbytes), ascending, -1 .. 1 with an exact 0.
const std::array<float, 16>& nf4_code_book();

// Any ggml type that ggml_quantize_chunk can write (F32/F16/BF16, legacy, K-, I- and FP4
// quants; i-quants that need an importance matrix included), by name; throws naming `what`.
ggml_type parse_weight_type(const std::string& name, const std::string& what);

// "int8", "int4", "nf4", "int2" or a ggml type name; throws naming `what`.
Grid parse_grid(const std::string& name, const std::string& what);

// In place: rows of n_per_row values rounded to the grid, each result rounded to F16 (the
// storage of a fake-quantized file). The scale anchors are rounded to F16 first, so applying
// the EdgeVLN grids to their own output changes nothing.
void fake_quantize_rows(const Grid& grid, float* rows, int64_t nrows, int64_t n_per_row,
                        const float* imatrix = nullptr);

}  // namespace edgevln::quant
