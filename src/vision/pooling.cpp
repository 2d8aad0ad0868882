#include "vision/pooling.h"

#include <edgevln/edgevln.h>

#include <cmath>

namespace edgevln::vision {

namespace {

struct Tap {
  int i0, i1;
  float w0, w1;
};

// PyTorch's area_pixel_compute_source_index for align_corners=False, then its clamping.
Tap source_taps(int dst, int in, int out) {
  const float scale = static_cast<float>(in) / static_cast<float>(out);
  float src = scale * (static_cast<float>(dst) + 0.5f) - 0.5f;
  if (src < 0) src = 0;
  const int i0 = static_cast<int>(src);
  const int i1 = i0 < in - 1 ? i0 + 1 : i0;
  const float w1 = src - static_cast<float>(i0);
  return {i0, i1, 1.0f - w1, w1};
}

}  // namespace

std::vector<float> bilinear_pooling_weights(int grid, int out) {
  if (grid <= 0 || out <= 0) throw Error("pooling: grid sizes must be positive");
  std::vector<float> weights(static_cast<size_t>(out) * out * grid * grid, 0.0f);
  for (int oy = 0; oy < out; ++oy) {
    const Tap ty = source_taps(oy, grid, out);
    for (int ox = 0; ox < out; ++ox) {
      const Tap tx = source_taps(ox, grid, out);
      float* row = &weights[static_cast<size_t>(oy * out + ox) * grid * grid];
      row[ty.i0 * grid + tx.i0] += ty.w0 * tx.w0;
      row[ty.i0 * grid + tx.i1] += ty.w0 * tx.w1;
      row[ty.i1 * grid + tx.i0] += ty.w1 * tx.w0;
      row[ty.i1 * grid + tx.i1] += ty.w1 * tx.w1;
    }
  }
  return weights;
}

std::vector<float> pool_tokens(const std::vector<float>& tokens, int grid, int out, int dim) {
  if (tokens.size() != static_cast<size_t>(grid) * grid * dim)
    throw Error("pooling: expected " + std::to_string(grid * grid) + " tokens of " +
                std::to_string(dim) + " values");
  const auto weights = bilinear_pooling_weights(grid, out);
  std::vector<float> pooled(static_cast<size_t>(out) * out * dim, 0.0f);
  for (int o = 0; o < out * out; ++o)
    for (int i = 0; i < grid * grid; ++i) {
      const float w = weights[static_cast<size_t>(o) * grid * grid + i];
      if (w == 0.0f) continue;
      for (int d = 0; d < dim; ++d)
        pooled[static_cast<size_t>(o) * dim + d] += w * tokens[static_cast<size_t>(i) * dim + d];
    }
  return pooled;
}

}  // namespace edgevln::vision
