#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "common/atomic-file.h"
#include "test-support.h"
#include "vision/image-io.h"
#include "vision/image-resize.h"

namespace edgevln::vision {

namespace {
Image gradient(int w, int h) {
  Image image{w, h, std::vector<uint8_t>(static_cast<size_t>(w) * h * 3)};
  for (size_t i = 0; i < image.rgb.size(); ++i) image.rgb[i] = static_cast<uint8_t>((i * 7) % 251);
  return image;
}
}  // namespace

TEST(ImageIo, PngRoundTripIsLossless) {
  const Image image = gradient(17, 9);
  const Image back = decode_image(encode_png(image), "round trip");
  EXPECT_EQ(back.width, 17);
  EXPECT_EQ(back.height, 9);
  EXPECT_EQ(back.rgb, image.rgb);
}

TEST(ImageIo, CorruptAndEmptyImagesAreErrors) {
  EXPECT_THROW(decode_image("", "empty"), Error);
  std::string png = encode_png(gradient(8, 8));
  EXPECT_THROW(decode_image(png.substr(0, 30), "cut png"), Error);
  std::string jpeg = "\xFF\xD8\xFF\xE0 this is no jpeg";
  try {
    decode_image(jpeg, "request field 'image'");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("request field 'image'"), std::string::npos);
  }
  EXPECT_THROW(load_image(test::scratch_dir("image") + "/missing.png"), Error);
}

TEST(ImageIo, APngThatFailsItsCrcIsRefused) {
  // A flipped bit inside the pixel data still decodes with stb_image, into wrong pixels.
  std::string png = encode_png(gradient(16, 16));
  const size_t idat = png.find("IDAT");
  ASSERT_NE(idat, std::string::npos);
  std::string damaged = png;
  damaged[idat + 10] = static_cast<char>(damaged[idat + 10] ^ 0x01);
  try {
    decode_image(damaged, "frames/000003.png");
    FAIL() << "a PNG with a bad CRC was decoded";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "frames/000003.png: PNG chunk IDAT at byte " +
                                         std::to_string(idat - 4) +
                                         " fails its CRC (the file is corrupt)");
  }
  EXPECT_THROW(decode_image(png.substr(0, png.size() - 12), "no IEND"), Error);
  EXPECT_NO_THROW(decode_image(png, "intact"));
}

TEST(ImageIo, DepthPngInMillimetres) {
  // An 8-bit PNG is not depth.
  EXPECT_THROW(decode_depth_png_mm(encode_png(gradient(4, 4)), "depth"), Error);
}

TEST(Resize, IdentityAndConstantImages) {
  const Image image = gradient(13, 11);
  EXPECT_EQ(resize_bicubic_pil(image, 13, 11).rgb, image.rgb);
  Image flat{40, 30, std::vector<uint8_t>(40 * 30 * 3, 77)};
  for (auto [w, h] : {std::pair{10, 7}, {384, 384}, {41, 29}}) {
    const Image r = resize_bicubic_pil(flat, w, h);
    for (uint8_t v : r.rgb) ASSERT_EQ(v, 77);  // weights are normalised: flat stays flat
  }
  EXPECT_THROW(resize_bicubic_pil(Image{}, 4, 4), Error);
}

// Pillow's own output, produced by tests/parity/resize_fixtures.py before this test runs.
TEST(Resize, MatchesPillowBitForBit) {
  const std::string dir = test::scratch_dir("resize-fixtures");
  int compared = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("src-", 0) != 0) continue;
    const Image source = load_image(entry.path().string());
    for (const auto& out : std::filesystem::directory_iterator(dir)) {
      const std::string out_name = out.path().filename().string();
      const std::string prefix = "pil-" + name.substr(4, name.size() - 8) + "-";
      if (out_name.rfind(prefix, 0) != 0) continue;
      const Image expected = load_image(out.path().string());
      const Image ours = resize_bicubic_pil(source, expected.width, expected.height);
      ASSERT_EQ(ours.rgb.size(), expected.rgb.size());
      size_t differing = 0;
      for (size_t i = 0; i < ours.rgb.size(); ++i) differing += ours.rgb[i] != expected.rgb[i];
      EXPECT_EQ(differing, 0u) << out_name;
      ++compared;
    }
  }
  EXPECT_GE(compared, 6) << "no Pillow fixtures in " << dir;
}

}  // namespace edgevln::vision
