#include "vision/image-io.h"

#include <zlib.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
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

// The header's size and sample format, read before stb_image: it refuses a header of more than
// 2^30 bytes of pixels, or a format PNG does not define, as an "unknown image type".
void check_png_header(const std::string& bytes, size_t at, uint32_t length, int max_side,
                      const std::string& what) {
  if (length != 13) throw Error(what + ": PNG IHDR chunk is " + std::to_string(length) +
                                " bytes, expected 13");
  const uint32_t width = big_endian(bytes, at + 8), height = big_endian(bytes, at + 12);
  const int depth = static_cast<uint8_t>(bytes[at + 16]);
  const int colour = static_cast<uint8_t>(bytes[at + 17]);
  const auto clamp = [](uint32_t v) { return static_cast<int>(std::min<uint32_t>(v, 1u << 30)); };
  check_dimensions(clamp(width), clamp(height), max_side, what);
  const bool valid = (colour == 0 && (depth == 1 || depth == 2 || depth == 4 || depth == 8 ||
                                      depth == 16)) ||
                     (colour == 3 && (depth == 1 || depth == 2 || depth == 4 || depth == 8)) ||
                     ((colour == 2 || colour == 4 || colour == 6) && (depth == 8 || depth == 16));
  if (!valid)
    throw Error(what + ": PNG IHDR: bit depth " + std::to_string(depth) + " with colour type " +
                std::to_string(colour) + " is not a PNG sample format");
}

// stb_image does not check a PNG's chunk CRCs: a damaged file would decode into wrong pixels
// without a word. Every chunk up to IEND must be whole and pass its CRC-32.
void check_png_chunks(const std::string& bytes, int max_side, const std::string& what) {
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
    if (at == 8) {
      if (type != "IHDR") throw Error(what + ": PNG starts with chunk " + type + ", expected IHDR");
      check_png_header(bytes, at, length, max_side, what);
    }
    if (type == "IEND") return;
    at += 12 + static_cast<size_t>(length);
  }
}

void append_bytes(void* context, void* data, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(data),
                                             static_cast<size_t>(size));
}

std::string first_bytes(const std::string& bytes) {
  std::string hex;
  for (size_t i = 0; i < std::min<size_t>(bytes.size(), 4); ++i) {
    char byte[4];
    std::snprintf(byte, sizeof byte, "%s%02X", i ? " " : "", static_cast<uint8_t>(bytes[i]));
    hex += byte;
  }
  return hex;
}

bool is_png(const std::string& bytes) {
  return bytes.compare(0, 8, "\x89PNG\r\n\x1a\n", 8) == 0;
}

// stb_image also decodes BMP, GIF, PSD, TGA, HDR, PIC and PNM, which no camera here sends, and
// its loaders of those take the same untrusted bytes (its 16-bit PNM loader reads past its
// buffer): only the two formats the readers name reach it.
void require_jpeg_or_png(const std::string& bytes, const std::string& what) {
  if (!is_png(bytes) && bytes.compare(0, 3, "\xff\xd8\xff", 3) != 0)
    throw Error(what + ": not a JPEG or PNG image: found first bytes " + first_bytes(bytes) +
                ", expected FF D8 FF (JPEG) or 89 50 4E 47 (PNG)");
}
}  // namespace

Image decode_image(const std::string& bytes, const std::string& what, int max_side) {
  if (bytes.empty()) throw Error(what + ": empty image data");
  if (bytes.size() > static_cast<size_t>(std::numeric_limits<int>::max()))
    throw Error(what + ": image data too large");
  require_jpeg_or_png(bytes, what);
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int size = static_cast<int>(bytes.size());
  int width = 0, height = 0, channels = 0;
  check_png_chunks(bytes, std::min(max_side, kMaxImageSide), what);
  if (!stbi_info_from_memory(data, size, &width, &height, &channels))
    throw Error(what + ": not a decodable JPEG or PNG image (" + stbi_failure_reason() + ")");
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
  if (!is_png(bytes))
    throw Error(what + ": expected a 16-bit single-channel PNG of depth in millimetres, found "
                "first bytes " + first_bytes(bytes) + " (not the PNG signature 89 50 4E 47)");
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int size =
      static_cast<int>(std::min<size_t>(bytes.size(), std::numeric_limits<int>::max()));
  int width = 0, height = 0, channels = 0;
  check_png_chunks(bytes, std::min(max_side, kMaxImageSide), what);
  if (!stbi_info_from_memory(data, size, &width, &height, &channels) ||
      !stbi_is_16_bit_from_memory(data, size) || channels != 1)
    throw Error(what + ": expected a 16-bit single-channel PNG of depth in millimetres");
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
