#include "sim/png-writer.h"

#include <zlib.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "common/file-kind.h"
#include "edgevln/edgevln.h"

namespace edgevln::sim {
namespace {

void put32(std::vector<uint8_t>& out, uint32_t v) {
  out.push_back(static_cast<uint8_t>(v >> 24));
  out.push_back(static_cast<uint8_t>(v >> 16));
  out.push_back(static_cast<uint8_t>(v >> 8));
  out.push_back(static_cast<uint8_t>(v));
}

void chunk(std::vector<uint8_t>& out, const char* type, const std::vector<uint8_t>& data) {
  put32(out, static_cast<uint32_t>(data.size()));
  const size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  const uLong crc = crc32(0L, out.data() + start, static_cast<uInt>(out.size() - start));
  put32(out, static_cast<uint32_t>(crc));
}

// raw: rows of `stride` bytes; bpp bytes per pixel (for the Sub filter).
std::vector<uint8_t> encode(int width, int height, int bit_depth, int colour_type,
                            const std::vector<uint8_t>& raw, size_t stride, size_t bpp) {
  std::vector<uint8_t> filtered;
  filtered.reserve((stride + 1) * static_cast<size_t>(height));
  for (int y = 0; y < height; ++y) {
    const uint8_t* row = raw.data() + static_cast<size_t>(y) * stride;
    filtered.push_back(1);  // Sub
    for (size_t x = 0; x < stride; ++x)
      filtered.push_back(static_cast<uint8_t>(row[x] - (x >= bpp ? row[x - bpp] : 0)));
  }
  uLongf size = compressBound(static_cast<uLong>(filtered.size()));
  std::vector<uint8_t> z(size);
  if (compress2(z.data(), &size, filtered.data(), static_cast<uLong>(filtered.size()), 6) != Z_OK)
    throw Error("png: zlib compression failed");
  z.resize(size);
  std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<uint8_t> ihdr;
  put32(ihdr, static_cast<uint32_t>(width));
  put32(ihdr, static_cast<uint32_t>(height));
  ihdr.push_back(static_cast<uint8_t>(bit_depth));
  ihdr.push_back(static_cast<uint8_t>(colour_type));
  ihdr.push_back(0);
  ihdr.push_back(0);
  ihdr.push_back(0);
  chunk(out, "IHDR", ihdr);
  chunk(out, "IDAT", z);
  chunk(out, "IEND", {});
  return out;
}

}  // namespace

std::vector<uint8_t> encode_png_rgb8(int width, int height, const std::vector<uint8_t>& rgb) {
  if (width <= 0 || height <= 0 ||
      rgb.size() != static_cast<size_t>(width) * static_cast<size_t>(height) * 3)
    throw Error("png: expected width*height*3 RGB bytes");
  return encode(width, height, 8, 2, rgb, static_cast<size_t>(width) * 3, 3);
}

std::vector<uint8_t> encode_png_gray16(int width, int height, const std::vector<uint16_t>& gray) {
  if (width <= 0 || height <= 0 ||
      gray.size() != static_cast<size_t>(width) * static_cast<size_t>(height))
    throw Error("png: expected width*height 16-bit samples");
  std::vector<uint8_t> raw(gray.size() * 2);
  for (size_t k = 0; k < gray.size(); ++k) {  // PNG samples are big-endian
    raw[2 * k] = static_cast<uint8_t>(gray[k] >> 8);
    raw[2 * k + 1] = static_cast<uint8_t>(gray[k] & 0xff);
  }
  return encode(width, height, 16, 0, raw, static_cast<size_t>(width) * 2, 2);
}

void write_file_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  require_replaceable_output(path);
  const std::string tmp = path + ".tmp";
  // A failed write (a full disk) says why and takes its temporary away with it.
  const auto fail = [&](const std::string& what) {
    const std::string why = std::strerror(errno ? errno : EIO);
    std::remove(tmp.c_str());
    throw Error(path + ": " + what + " (" + why + ")");
  };
  errno = 0;
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) fail("cannot open for writing");
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  const int saved = errno;
  if (std::fclose(f) != 0 || !written) {
    if (!written) errno = saved;
    fail("write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    fail("cannot rename the temporary file into place");
}

void write_png_rgb8(const std::string& path, int width, int height,
                    const std::vector<uint8_t>& rgb) {
  write_file_bytes(path, encode_png_rgb8(width, height, rgb));
}

void write_png_gray16(const std::string& path, int width, int height,
                      const std::vector<uint16_t>& gray) {
  write_file_bytes(path, encode_png_gray16(width, height, gray));
}

}  // namespace edgevln::sim
