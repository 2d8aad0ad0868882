// Decoding and encoding camera images (JPEG, PNG; 16-bit PNG depth in millimetres).
#pragma once

#include <edgevln/edgevln.h>

#include <string>

namespace edgevln::vision {

// The largest side any image may have; callers may ask for less (checked before decoding).
constexpr int kMaxImageSide = 16384;

// `what` names the source in errors (a file path, "request field 'image'", ...).
Image decode_image(const std::string& bytes, const std::string& what, int max_side = kMaxImageSide);
Image load_image(const std::string& path);
// 16-bit single-channel PNG in millimetres; 0 becomes "no reading".
DepthImage decode_depth_png_mm(const std::string& bytes, const std::string& what,
                               int max_side = kMaxImageSide);
std::string encode_png(const Image& image);

}  // namespace edgevln::vision
