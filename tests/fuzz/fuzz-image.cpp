// Camera image decoding: every input through vision::decode_image (JPEG/PNG to RGB, with the
// PNG chunk CRC checks) and vision::decode_depth_png_mm (16-bit PNG depth), at the largest side
// the readers allow (vision::kMaxImageSide, what load_image and the frame reader use).
// A mutated PNG almost never keeps its chunk CRCs, so it would stop at that check: each PNG
// input also runs with its CRCs recomputed, to reach stb_image's decoder behind it.
#include <zlib.h>

#include <cstdint>
#include <string>

#include "fuzz-support.h"
#include "vision/image-io.h"

using namespace edgevln;

namespace {

bool is_png(const std::string& bytes) {
  return bytes.compare(0, 8, "\x89PNG\r\n\x1a\n", 8) == 0;
}

uint32_t big_endian(const std::string& bytes, size_t at) {
  uint32_t v = 0;
  for (size_t k = 0; k < 4; ++k) v = v << 8 | static_cast<uint8_t>(bytes[at + k]);
  return v;
}

// `bytes` with the CRC of every whole chunk up to IEND made right; "" when it is no PNG.
std::string with_png_crcs_fixed(std::string bytes) {
  if (!is_png(bytes)) return "";
  for (size_t at = 8; at + 12 <= bytes.size();) {
    const uint32_t length = big_endian(bytes, at);
    if (length > bytes.size() - at - 12) break;
    const uint32_t crc = static_cast<uint32_t>(
        crc32(0L, reinterpret_cast<const Bytef*>(bytes.data() + at + 4), length + 4));
    for (size_t k = 0; k < 4; ++k)
      bytes[at + 8 + length + k] = static_cast<char>((crc >> (24 - 8 * k)) & 0xFF);
    if (bytes.compare(at + 4, 4, "IEND") == 0) break;
    at += 12 + static_cast<size_t>(length);
  }
  return bytes;
}

// The readers take JPEG and PNG only (depth: PNG only); stb_image's other loaders must not see
// the bytes, so an image of another format that decodes is a finding too.
void decode(const std::string& bytes) {
  const bool jpeg = bytes.compare(0, 3, "\xff\xd8\xff", 3) == 0;
  fuzz::expect_clean([&] {
    (void)vision::decode_image(bytes, "fuzz image");
    if (!jpeg && !is_png(bytes)) fuzz::finding("decode_image accepted a non-JPEG, non-PNG input");
  });
  fuzz::expect_clean([&] {
    (void)vision::decode_depth_png_mm(bytes, "fuzz depth");
    if (!is_png(bytes)) fuzz::finding("decode_depth_png_mm accepted a non-PNG input");
  });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  decode(bytes);
  const std::string fixed = with_png_crcs_fixed(bytes);
  if (!fixed.empty() && fixed != bytes) decode(fixed);
  return 0;
}
