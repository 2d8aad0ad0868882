// A recorded frame directory's meta.json and poses.jsonl (eval::FrameDirectory, what
// RecordedFrames::open and `edgevln run` read), then its frames loaded. The input is meta.json,
// a NUL byte, poses.jsonl; an empty part leaves that file out. frames/ holds two valid 2x2
// PNGs and depth/ their 16-bit depth PNGs, so a directory whose files agree opens.
#include <zlib.h>

#include <cstdint>
#include <filesystem>
#include <string>

#include "eval/frame-directory.h"
#include "fuzz-support.h"
#include "vision/image-io.h"

using namespace edgevln;

namespace {

void put_u32(std::string& out, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8)
    out.push_back(static_cast<char>((v >> shift) & 0xFF));
}

void put_chunk(std::string& out, const char* type, const std::string& body) {
  put_u32(out, static_cast<uint32_t>(body.size()));
  const std::string typed = std::string(type, 4) + body;
  out += typed;
  put_u32(out, static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(typed.data()),
                                           static_cast<uInt>(typed.size()))));
}

// A 2x2 16-bit greyscale PNG: what `edgevln record` writes as depth in millimetres.
std::string depth_png() {
  std::string ihdr;
  put_u32(ihdr, 2);
  put_u32(ihdr, 2);
  ihdr += std::string("\x10\x00\x00\x00\x00", 5);  // depth 16, greyscale, no interlace
  const std::string rows("\x00\x03\xe8\x00\x00\x00\x07\xd0\x0b\xb8", 10);  // filter 0 + 2 pixels
  uLongf packed_size = compressBound(static_cast<uLong>(rows.size()));
  std::string packed(packed_size, '\0');
  compress(reinterpret_cast<Bytef*>(packed.data()), &packed_size,
           reinterpret_cast<const Bytef*>(rows.data()), static_cast<uLong>(rows.size()));
  packed.resize(packed_size);
  std::string png("\x89PNG\r\n\x1a\n", 8);
  put_chunk(png, "IHDR", ihdr);
  put_chunk(png, "IDAT", packed);
  put_chunk(png, "IEND", "");
  return png;
}

void make_frames(const std::string& dir) {
  std::filesystem::create_directories(dir + "/frames");
  std::filesystem::create_directories(dir + "/depth");
  Image image;
  image.width = 2;
  image.height = 2;
  image.rgb = {255, 0, 0, 0, 255, 0, 0, 0, 255, 128, 128, 128};
  const std::string png = vision::encode_png(image);
  fuzz::write_file(dir + "/frames/000000.png", png);
  fuzz::write_file(dir + "/frames/000001.png", png);
  fuzz::write_file(dir + "/depth/000000.png", depth_png());
  fuzz::write_file(dir + "/depth/000001.png", depth_png());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& dir = fuzz::input_dir();
  static const bool frames_made = (make_frames(dir), true);
  (void)frames_made;
  const auto [meta, poses] = fuzz::split_at_nul(fuzz::as_view(data, size));
  const std::string meta_path = dir + "/meta.json", poses_path = dir + "/poses.jsonl";
  fuzz::remove_file(meta_path);
  fuzz::remove_file(poses_path);
  if (!meta.empty()) fuzz::write_file(meta_path, meta);
  if (!poses.empty()) fuzz::write_file(poses_path, poses);
  fuzz::expect_clean([&] {
    const eval::FrameDirectory frames(dir);
    for (size_t i = 0; i < frames.size(); ++i) {
      (void)frames.timestamp(i);
      (void)frames.load(i);
    }
  });
  return 0;
}
