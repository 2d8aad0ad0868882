#include "vision/preprocess.h"

#include "vision/image-resize.h"

namespace edgevln::vision {

std::vector<float> preprocess_image(const Image& image, int size, const std::vector<float>& mean,
                                    const std::vector<float>& stddev) {
  if (image.width <= 0 || image.height <= 0)
    throw Error("image has zero size (" + std::to_string(image.width) + "x" +
                std::to_string(image.height) + ")");
  const Image resized = resize_bicubic_pil(image, size, size);
  const size_t plane = static_cast<size_t>(size) * size;
  std::vector<float> out(plane * 3);
  for (size_t i = 0; i < plane; ++i)
    for (int c = 0; c < 3; ++c) {
      const float x = static_cast<float>(resized.rgb[i * 3 + c]) / 255.0f;
      out[c * plane + i] = (x - mean[c]) / stddev[c];
    }
  return out;
}

}  // namespace edgevln::vision
