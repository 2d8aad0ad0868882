// StreamVLN's image processor: squash-resize to size x size (Pillow bicubic), x/255, then
// (x - mean) / std per channel; planar output as the patch convolution reads it.
#pragma once

#include <edgevln/edgevln.h>

#include <vector>

namespace edgevln::vision {

// Returns 3 planes of size*size floats (R, G, B), each row-major.
std::vector<float> preprocess_image(const Image& image, int size, const std::vector<float>& mean,
                                    const std::vector<float>& stddev);

}  // namespace edgevln::vision
