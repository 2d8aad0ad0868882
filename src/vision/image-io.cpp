#include "vision/image-io.h"

#include <zlib.h>
#include <algorithm>
#include <cmath>
#include <limits>

#include "common/atomic-file.h"
#include "stb_image.h"
#include "stb_image_write.h"

namespace edgevln::vision {

namespace {
void check_dimensions(int width, int height, int max_side, const std::string& what) {
  if (width <= 0 || height <= 0)
    throw Error(what + ": image has zero size (" + std::to_string(width) + "x" +
                std::to_string(height) + ")");
  if (width > max_side || height > max_side)
    throw Error(what + ": image is " + std::to_string(width) + "x" + std::to_string(height) +
                ", larger than the " + std::to_string(max_side) + " pixel limit per side");
}

uint32_t big_endian(const std::string& bytes, size_t at) {
  const auto byte = [&](size_t k) {
    return static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + k]));
  };
  return byte(0) << 24 | byte(1) << 16 | byte(2) << 8 | byte(3);
}

// stb_image does not check a PNG's chunk CRCs: a damaged file would decode into wrong pixels
// without a word. Every chunk up to IEND must be whole and pass its CRC-32.
void check_png_chunks(const std::string& bytes, const std::string& what) {
  static const char kSignature[] = "\x89PNG\r\n\x1a\n";
  if (bytes.compare(0, 8, kSignature, 8) != 0) return;  // not a PNG: stb_image decides
  for (size_t at = 8;;) {
    if (at + 12 > bytes.size())
      throw Error(what + ": PNG truncated at byte " + std::to_string(at) + " (no IEND chunk)");
    const uint32_t length = big_endian(bytes, at);
    if (length > bytes.size() - at - 12)
      throw Error(what + ": PNG chunk at byte " + std::to_string(at) + " claims " +
                  std::to_string(length) + " bytes, past the end of the file");
    const std::string type = bytes.substr(at + 4, 4);
    const uint32_t stored = big_endian(bytes, at + 8 + length);
    const uint32_t computed = static_cast<uint32_t>(
        crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(bytes.data() + at + 4),
              static_cast<uInt>(length + 4)));
    if (stored != computed)
      throw Error(what + ": PNG chunk " + type + " at byte " + std::to_string(at) +
                  " fails its CRC (the file is corrupt)");
    if (type == "IEND") return;
    at += 12 + static_cast<size_t>(length);
  }
}

void append_bytes(void* context, void* data, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(data),
                                             static_cast<size_t>(size));
}
}  // namespace

Image decode_image(const std::string& bytes, const std::string& what, int max_side) {
  if (bytes.empty()) throw Error(what + ": empty image data");
  if (bytes.size() > static_cast<size_t>(std::numeric_limits<int>::max()))
    throw Error(what + ": image data too large");
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int size = static_cast<int>(bytes.size());
  int width = 0, height = 0, channels = 0;
  if (!stbi_info_from_memory(data, size, &width, &height, &channels))
    throw Error(what + ": not a decodable JPEG or PNG image (" + stbi_failure_reason() + ")");
  check_png_chunks(bytes, what);
  check_dimensions(width, height, std::min(max_side, kMaxImageSide), what);
  stbi_uc* pixels = stbi_load_from_memory(data, size, &width, &height, &channels, 3);
  if (!pixels) throw Error(what + ": corrupt image (" + stbi_failure_reason() + ")");
  Image image;
  image.width = width;
  image.height = height;
  image.rgb.assign(pixels, pixels + static_cast<size_t>(width) * height * 3);
  stbi_image_free(pixels);
  return image;
}

Image load_image(const std::string& path) {
  return decode_image(read_file(path), path);
}

DepthImage decode_depth_png_mm(const std::string& bytes, const std::string& what, int max_side) {
  if (bytes.empty()) throw Error(what + ": empty depth data");
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int size =
      static_cast<int>(std::min<size_t>(bytes.size(), std::numeric_limits<int>::max()));
  int width = 0, height = 0, channels = 0;
  if (!stbi_info_from_memory(data, size, &width, &height, &channels) ||
      !stbi_is_16_bit_from_memory(data, size) || channels != 1)
    throw Error(what + ": expected a 16-bit single-channel PNG of depth in millimetres");
  check_png_chunks(bytes, what);
  check_dimensions(width, height, std::min(max_side, kMaxImageSide), what);
  stbi_us* pixels = stbi_load_16_from_memory(data, size, &width, &height, &channels, 1);
  if (!pixels) throw Error(what + ": corrupt depth PNG (" + stbi_failure_reason() + ")");
  DepthImage depth;
  depth.width = width;
  depth.height = height;
  depth.metres.resize(static_cast<size_t>(width) * height);
  for (size_t i = 0; i < depth.metres.size(); ++i)
    depth.metres[i] = pixels[i] ? static_cast<float>(pixels[i]) / 1000.0f
                                : std::numeric_limits<float>::quiet_NaN();
  stbi_image_free(pixels);
  return depth;
}

std::string encode_png(const Image& image) {
  std::string out;
  if (!stbi_write_png_to_func(append_bytes, &out, image.width, image.height, 3, image.rgb.data(),
                              image.width * 3))
    throw Error("cannot encode a " + std::to_string(image.width) + "x" +
                std::to_string(image.height) + " PNG");
  return out;
}

}  // namespace edgevln::vision
