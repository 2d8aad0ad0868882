#include "vision/image-resize.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace edgevln::vision {

namespace {

// Pillow keeps 8-bit resampling in fixed point with this many fraction bits.
constexpr int kPrecisionBits = 32 - 8 - 2;

double bicubic(double x) {
  constexpr double a = -0.5;
  x = std::fabs(x);
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0;
  if (x < 2.0) return (((x - 5.0) * x + 8.0) * x - 4.0) * a;
  return 0.0;
}

struct Taps {
  int ksize = 0;
  std::vector<int> first, count;  // per output index
  std::vector<int32_t> weights;   // ksize per output index, fixed point
};

Taps precompute(int in_size, int out_size) {
  const double scale = static_cast<double>(in_size) / out_size;
  const double filter_scale = std::max(scale, 1.0);
  const double support = 2.0 * filter_scale;
  Taps taps;
  taps.ksize = static_cast<int>(std::ceil(support)) * 2 + 1;
  taps.first.resize(out_size);
  taps.count.resize(out_size);
  taps.weights.assign(static_cast<size_t>(out_size) * taps.ksize, 0);
  std::vector<double> k(taps.ksize);
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = (xx + 0.5) * scale;
    const double inv = 1.0 / filter_scale;
    int xmin = static_cast<int>(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = static_cast<int>(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    xmax -= xmin;
    double sum = 0.0;
    for (int x = 0; x < xmax; ++x) {
      k[x] = bicubic((x + xmin - center + 0.5) * inv);
      sum += k[x];
    }
    for (int x = 0; x < taps.ksize; ++x) {
      const double w = x < xmax ? (sum != 0.0 ? k[x] / sum : k[x]) : 0.0;
      const double fixed = w * (1 << kPrecisionBits);
      taps.weights[static_cast<size_t>(xx) * taps.ksize + x] =
          static_cast<int32_t>(w < 0 ? -0.5 + fixed : 0.5 + fixed);
    }
    taps.first[xx] = xmin;
    taps.count[xx] = xmax;
  }
  return taps;
}

uint8_t clip8(int32_t value) {
  const int32_t shifted = value >> kPrecisionBits;
  return static_cast<uint8_t>(shifted < 0 ? 0 : shifted > 255 ? 255 : shifted);
}

}  // namespace

Image resize_bicubic_pil(const Image& image, int width, int height) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<size_t>(image.width) * image.height * 3)
    throw Error("resize: image of " + std::to_string(image.width) + "x" +
                std::to_string(image.height) + " holds " + std::to_string(image.rgb.size()) +
                " bytes, expected width*height*3");
  if (width <= 0 || height <= 0) throw Error("resize: target size must be positive");
  const Taps horizontal = precompute(image.width, width);
  const Taps vertical = precompute(image.height, height);

  // Pillow resizes horizontally first, over only the rows the vertical pass reads, and
  // rounds the intermediate image to 8 bits.
  const bool need_horizontal = width != image.width;
  const bool need_vertical = height != image.height;
  const int row_first = vertical.first[0];
  const int row_last = vertical.first[height - 1] + vertical.count[height - 1];

  Image temp;
  const Image* source = &image;
  int row_offset = 0;
  if (need_horizontal) {
    temp.width = width;
    temp.height = need_vertical ? row_last - row_first : image.height;
    const int y0 = need_vertical ? row_first : 0;
    temp.rgb.resize(static_cast<size_t>(temp.width) * temp.height * 3);
    for (int y = 0; y < temp.height; ++y) {
      const uint8_t* in = &image.rgb[static_cast<size_t>(y + y0) * image.width * 3];
      uint8_t* out = &temp.rgb[static_cast<size_t>(y) * width * 3];
      for (int xx = 0; xx < width; ++xx) {
        const int32_t* k = &horizontal.weights[static_cast<size_t>(xx) * horizontal.ksize];
        const int xmin = horizontal.first[xx];
        int32_t s[3] = {1 << (kPrecisionBits - 1), 1 << (kPrecisionBits - 1),
                        1 << (kPrecisionBits - 1)};
        for (int x = 0; x < horizontal.count[xx]; ++x)
          for (int c = 0; c < 3; ++c) s[c] += in[(x + xmin) * 3 + c] * k[x];
        for (int c = 0; c < 3; ++c) out[xx * 3 + c] = clip8(s[c]);
      }
    }
    source = &temp;
    row_offset = need_vertical ? row_first : 0;
  }
  if (!need_vertical) return need_horizontal ? temp : image;

  Image result;
  result.width = width;
  result.height = height;
  result.rgb.resize(static_cast<size_t>(width) * height * 3);
  for (int yy = 0; yy < height; ++yy) {
    const int32_t* k = &vertical.weights[static_cast<size_t>(yy) * vertical.ksize];
    const int ymin = vertical.first[yy] - row_offset;
    uint8_t* out = &result.rgb[static_cast<size_t>(yy) * width * 3];
    for (int xx = 0; xx < width * 3; ++xx) {
      int32_t s = 1 << (kPrecisionBits - 1);
      for (int y = 0; y < vertical.count[yy]; ++y)
        s += source->rgb[static_cast<size_t>(y + ymin) * width * 3 + xx] * k[y];
      out[xx] = clip8(s);
    }
  }
  return result;
}

}  // namespace edgevln::vision
