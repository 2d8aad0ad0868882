#include "quant/grids.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cmath>

#include <cctype>

#include "model/tensor-encode.h"

namespace edgevln::quant {

namespace {

float f16_round(float x) { return ggml_fp16_to_fp32(ggml_fp32_to_fp16(x)); }

// Symmetric per-row absmax, levels -127..127.
void int8_row(float* x, int64_t n) {
  float amax = 0;
  for (int64_t i = 0; i < n; ++i) amax = std::max(amax, std::fabs(x[i]));
  const float anchor = f16_round(amax);
  if (anchor == 0) {
    std::fill(x, x + n, 0.0f);
    return;
  }
  const float scale = anchor / 127.0f;
  for (int64_t i = 0; i < n; ++i) {
    const float q = std::clamp(std::nearbyint(x[i] / scale), -127.0f, 127.0f);
    x[i] = f16_round(q * scale);
  }
}

// Asymmetric group-wise min-max with 2^bits levels: x = min + q * (max - min) / (levels - 1).
void minmax_groups(float* x, int64_t n, int64_t group, int levels) {
  for (int64_t g0 = 0; g0 < n; g0 += group) {
    const int64_t g1 = std::min(n, g0 + group);
    float lo = x[g0], hi = x[g0];
    for (int64_t i = g0; i < g1; ++i) lo = std::min(lo, x[i]), hi = std::max(hi, x[i]);
    lo = f16_round(lo);
    hi = f16_round(hi);
    const float step = (hi - lo) / static_cast<float>(levels - 1);
    for (int64_t i = g0; i < g1; ++i) {
      if (!(step > 0)) {
        x[i] = lo;
        continue;
      }
      const float q = std::clamp(std::nearbyint((x[i] - lo) / step), 0.0f,
                                 static_cast<float>(levels - 1));
      x[i] = f16_round(q == static_cast<float>(levels - 1) ? hi : lo + q * step);
    }
  }
}

void nf4_blocks(float* x, int64_t n) {
  const auto& code = nf4_code_book();
  for (int64_t b0 = 0; b0 < n; b0 += kNf4Block) {
    const int64_t b1 = std::min(n, b0 + kNf4Block);
    float amax = 0;
    for (int64_t i = b0; i < b1; ++i) amax = std::max(amax, std::fabs(x[i]));
    const float anchor = f16_round(amax);
    for (int64_t i = b0; i < b1; ++i) {
      if (anchor == 0) {
        x[i] = 0;
        continue;
      }
      const float v = x[i] / anchor;
      size_t best = 0;
      for (size_t k = 1; k < code.size(); ++k)
        if (std::fabs(code[k] - v) < std::fabs(code[best] - v)) best = k;
      x[i] = f16_round(code[best] * anchor);
    }
  }
}

bool quantizable(ggml_type t) {
  switch (t) {
    case GGML_TYPE_F32: case GGML_TYPE_F16: case GGML_TYPE_BF16:
    case GGML_TYPE_Q1_0: case GGML_TYPE_Q2_0: case GGML_TYPE_Q4_0: case GGML_TYPE_Q4_1:
    case GGML_TYPE_Q5_0: case GGML_TYPE_Q5_1: case GGML_TYPE_Q8_0: case GGML_TYPE_MXFP4:
    case GGML_TYPE_NVFP4: case GGML_TYPE_Q2_K: case GGML_TYPE_Q3_K: case GGML_TYPE_Q4_K:
    case GGML_TYPE_Q5_K: case GGML_TYPE_Q6_K: case GGML_TYPE_TQ1_0: case GGML_TYPE_TQ2_0:
    case GGML_TYPE_IQ2_XXS: case GGML_TYPE_IQ2_XS: case GGML_TYPE_IQ3_XXS: case GGML_TYPE_IQ3_S:
    case GGML_TYPE_IQ2_S: case GGML_TYPE_IQ1_S: case GGML_TYPE_IQ1_M: case GGML_TYPE_IQ4_NL:
    case GGML_TYPE_IQ4_XS:
      return true;
    default:
      return false;
  }
}

std::string lowercase(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

ggml_type parse_weight_type(const std::string& name, const std::string& what) {
  const std::string wanted = lowercase(name);
  for (int t = 0; t < GGML_TYPE_COUNT; ++t) {
    const auto type = static_cast<ggml_type>(t);
    if (quantizable(type) && lowercase(ggml_type_name(type)) == wanted) return type;
  }
  std::string list;
  for (int t = 0; t < GGML_TYPE_COUNT; ++t)
    if (quantizable(static_cast<ggml_type>(t)))
      list += (list.empty() ? "" : ", ") + lowercase(ggml_type_name(static_cast<ggml_type>(t)));
  throw Error(what + ": unknown ggml weight type '" + name + "' (expected one of " + list + ")");
}

const std::array<float, 16>& nf4_code_book() {
  // bitsandbytes functional.py, NF4 (QLoRA, Dettmers et al. 2023).
  static const std::array<float, 16> code = {
      -1.0f,
      -0.6961928009986877f,
      -0.5250730514526367f,
      -0.39491748809814453f,
      -0.28444138169288635f,
      -0.18477343022823334f,
      -0.09105003625154495f,
      0.0f,
      0.07958029955625534f,
      0.16093020141124725f,
      0.24611230194568634f,
      0.33791524171829224f,
      0.44070982933044434f,
      0.5626170039176941f,
      0.7229568362236023f,
      1.0f};
  return code;
}

std::string Grid::name() const {
  switch (kind) {
    case GridKind::Int8: return "int8";
    case GridKind::Int4: return "int4";
    case GridKind::Nf4: return "nf4";
    case GridKind::Int2: return "int2";
    default: return ggml_type_name(ggml);
  }
}

int64_t Grid::group_size() const {
  switch (kind) {
    case GridKind::Int8: return 0;
    case GridKind::Int4: return kInt4Group;
    case GridKind::Nf4: return kNf4Block;
    case GridKind::Int2: return kInt2Group;
    default: return ggml_blck_size(ggml);
  }
}

Grid parse_grid(const std::string& name, const std::string& what) {
  const std::string lower = lowercase(name);
  if (lower == "int8") return {GridKind::Int8, GGML_TYPE_COUNT};
  if (lower == "int4") return {GridKind::Int4, GGML_TYPE_COUNT};
  if (lower == "nf4") return {GridKind::Nf4, GGML_TYPE_COUNT};
  if (lower == "int2") return {GridKind::Int2, GGML_TYPE_COUNT};
  try {
    return {GridKind::Ggml, parse_weight_type(name, what)};
  } catch (const Error&) {
    throw Error(what + ": unknown grid '" + name +
                "' (expected int8, int4, nf4, int2 or a ggml type such as q4_0, iq4_nl, q2_k)");
  }
}

void fake_quantize_rows(const Grid& grid, float* rows, int64_t nrows, int64_t n_per_row,
                        const float* imatrix) {
  if (grid.kind == GridKind::Ggml) {
    const auto bytes = model::encode_rows(grid.ggml, rows, nrows, n_per_row, imatrix);
    const auto back = model::decode_rows(grid.ggml, bytes.data(), nrows, n_per_row);
    for (size_t i = 0; i < back.size(); ++i) rows[i] = f16_round(back[i]);
    return;
  }
  for (int64_t r = 0; r < nrows; ++r) {
    float* x = rows + r * n_per_row;
    switch (grid.kind) {
      case GridKind::Int8: int8_row(x, n_per_row); break;
      case GridKind::Int4: minmax_groups(x, n_per_row, kInt4Group, 16); break;
      case GridKind::Int2: minmax_groups(x, n_per_row, kInt2Group, 4); break;
      case GridKind::Nf4: nf4_blocks(x, n_per_row); break;
      default: break;
    }
  }
}

}  // namespace edgevln::quant
