// StreamVLN's spatial pooling of projected patch tokens: view g x g, bilinear resize to
// out x out as PyTorch F.interpolate(mode='bilinear', align_corners=False, antialias=False).
#pragma once

#include <vector>

namespace edgevln::vision {

// Weights of the linear map from g*g input tokens to out*out output tokens, row-major by
// output token: weights[o * g * g + i]. Both grids are row-major (index = row * side + col).
std::vector<float> bilinear_pooling_weights(int grid, int out);

// Applies the map to `tokens` (g*g rows of `dim` floats) on the CPU; the reference for tests.
std::vector<float> pool_tokens(const std::vector<float>& tokens, int grid, int out, int dim);

}  // namespace edgevln::vision
