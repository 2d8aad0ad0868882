// Pillow's bicubic resampling of 8-bit RGB (Image.resize(..., BICUBIC)), reproduced bit for
// bit: StreamVLN's SigLIP processor resizes through PIL, so any other bicubic changes pixels.
#pragma once

#include <edgevln/edgevln.h>

namespace edgevln::vision {

Image resize_bicubic_pil(const Image& image, int width, int height);

}  // namespace edgevln::vision
