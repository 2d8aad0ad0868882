#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "test-support.h"

using namespace edgevln;

TEST(VisionEncoder, EncodesAnySizeDeterministically) {
  const auto files = test::tiny_backbone();
  auto encoder = VisionEncoder::load(files.vision_path);
  EXPECT_EQ(encoder->tokens_per_frame(), 16);
  EXPECT_EQ(encoder->embedding_dim(), 256);
  Image image{31, 17, std::vector<uint8_t>(31 * 17 * 3)};
  for (size_t i = 0; i < image.rgb.size(); ++i) image.rgb[i] = static_cast<uint8_t>(i * 13);
  const auto a = encoder->encode(image);
  const auto b = encoder->encode(image);  // the graph is reused; the result must not drift
  ASSERT_EQ(a.size(), 16u * 256u);
  EXPECT_EQ(a, b);
  for (float v : a) ASSERT_TRUE(std::isfinite(v));
  Image other = image;
  other.rgb[0] ^= 0xFF;
  EXPECT_NE(encoder->encode(other), a);
}

// The hidden state entering each tower layer (Hugging Face's hidden_states[L]): the tower's
// output by default, each layer's on request (the graph rebuilt when the layer changes, the
// rows unchanged), and its mean over patches is tower_mean at the feature layer.
TEST(VisionEncoder, ReturnsTheHiddenStateEnteringAnyTowerLayer) {
  const auto files = test::tiny_backbone();
  auto encoder = VisionEncoder::load(files.vision_path);
  ASSERT_EQ(encoder->feature_layer(), 2);
  Image image{31, 17, std::vector<uint8_t>(31 * 17 * 3)};
  for (size_t i = 0; i < image.rgb.size(); ++i) image.rgb[i] = static_cast<uint8_t>(i * 29);
  std::vector<float> mean, output;
  const auto rows = encoder->encode(image, nullptr, &mean, &output);
  const size_t patches = 8 * 8, width = static_cast<size_t>(encoder->tower_width());
  ASSERT_EQ(output.size(), patches * width);
  for (size_t c = 0; c < width; ++c) {
    double sum = 0;
    for (size_t p = 0; p < patches; ++p) sum += output[p * width + c];
    EXPECT_NEAR(sum / patches, mean[c], 1e-4 * (1.0 + std::fabs(mean[c]))) << "channel " << c;
  }
  std::vector<std::vector<float>> states(3);
  for (int layer : {0, 1, 2, 1}) {
    EXPECT_EQ(encoder->encode(image, nullptr, nullptr, &states[static_cast<size_t>(layer)], layer),
              rows)
        << "layer " << layer;
    ASSERT_EQ(states[static_cast<size_t>(layer)].size(), patches * width);
  }
  EXPECT_EQ(states[2], output);
  EXPECT_NE(states[0], states[1]);
  EXPECT_NE(states[1], states[2]);
  std::vector<float> again;
  encoder->encode(image, nullptr, nullptr, &again, 0);
  EXPECT_EQ(again, states[0]);
  for (int bad : {-2, 3})
    EXPECT_THROW(encoder->encode(image, nullptr, nullptr, &again, bad), Error);
}

TEST(VisionEncoder, RejectsZeroSizedImagesAndWrongFiles) {
  const auto files = test::tiny_backbone();
  auto encoder = VisionEncoder::load(files.vision_path);
  EXPECT_THROW(encoder->encode(Image{}), Error);
  EXPECT_THROW(VisionEncoder::load(files.llm_path), Error);  // an LLM is not a vision file
}

// The tiny preset's vision file with the given tower, written once into its own folder.
std::unique_ptr<VisionEncoder> tiny_tower(model::SynthOptions::VisionInit init,
                                          const std::string& dir) {
  model::SynthOptions options;
  options.vocab_path = test::qwen2_vocab();
  options.preset = "tiny";
  options.seed = 3;
  options.vision_init = init;
  options.write_llm = false;
  options.out_dir = test::scratch_dir(dir);
  return VisionEncoder::load(model::synthesize_backbone(options).vision_path);
}

// The structured tower (synth --vision-init structured) must keep the frame's layout: through
// the real encoder (patch conv, blocks, mlp2x_gelu projector, bilinear pooling) each pooled
// token is a fixed linear function of its region's mean colour, so a frame whose left half is
// one colour and right half another gives the two colours' tokens in the two halves.
TEST(VisionEncoder, TheStructuredTowerKeepsEachRegionsColour) {
  auto encoder = tiny_tower(model::SynthOptions::VisionInit::Structured, "structured-tower");
  const int size = encoder->image_size(), dim = encoder->embedding_dim();
  const int grid = static_cast<int>(std::lround(std::sqrt(encoder->tokens_per_frame())));
  auto frame = [size](std::array<uint8_t, 3> left, std::array<uint8_t, 3> right) {
    Image image{size, size, std::vector<uint8_t>(static_cast<size_t>(size * size * 3))};
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x)
        for (int c = 0; c < 3; ++c)
          image.rgb[static_cast<size_t>((y * size + x) * 3 + c)] =
              x < size / 2 ? left[c] : right[c];
    return image;
  };
  const std::array<uint8_t, 3> red{200, 40, 100}, teal{20, 160, 60}, mid{110, 100, 80};
  const auto a = encoder->encode(frame(red, red));
  const auto b = encoder->encode(frame(teal, teal));
  const auto m = encoder->encode(frame(mid, mid));
  const auto split = encoder->encode(frame(red, teal));
  auto row = [dim](const std::vector<float>& v, int token) {
    return std::vector<float>(v.begin() + token * dim, v.begin() + (token + 1) * dim);
  };
  double scale = 0, a_b = 0;
  for (int i = 0; i < dim; ++i) {
    scale = std::max(scale, static_cast<double>(std::fabs(a[static_cast<size_t>(i)])));
    a_b += std::fabs(a[static_cast<size_t>(i)] - b[static_cast<size_t>(i)]);
  }
  ASSERT_GT(scale, 0.1);
  EXPECT_GT(a_b / dim, 0.05 * scale);  // the two colours give different tokens
  for (int token = 0; token < grid * grid; ++token) {
    const auto ra = row(a, token), rb = row(b, token), rm = row(m, token), rs = row(split, token);
    const bool left = token % grid < grid / 2;
    for (int i = 0; i < dim; ++i) {
      // Uniform frames: every token the same, and linear in the colour (through the GELU).
      ASSERT_NEAR(ra[static_cast<size_t>(i)], a[static_cast<size_t>(i)], 1e-4 * scale);
      ASSERT_NEAR(ra[static_cast<size_t>(i)] + rb[static_cast<size_t>(i)],
                  2 * rm[static_cast<size_t>(i)], 1e-3 * scale);
      ASSERT_NEAR(rs[static_cast<size_t>(i)],
                  left ? ra[static_cast<size_t>(i)] : rb[static_cast<size_t>(i)], 1e-3 * scale)
          << "token " << token;
    }
  }
}

// The located tower (synth --vision-init located): through the real encoder, pooled token q
// writes its region's features into its own slot of the row, dimensions [16 q, 16 q + 16) at
// the tiny width: the mean normalised colour per channel first (SigLIP's (x / 255 - 0.5) / 0.5),
// the slot's marker 1 last, and nothing outside the slot.
TEST(VisionEncoder, TheLocatedTowerWritesEachRegionIntoItsOwnSlot) {
  auto encoder = tiny_tower(model::SynthOptions::VisionInit::Located, "located-tower");
  const int size = encoder->image_size(), dim = encoder->embedding_dim();
  const int tokens = encoder->tokens_per_frame(), slot = dim / tokens;
  const int grid = static_cast<int>(std::lround(std::sqrt(tokens)));
  ASSERT_EQ(slot, 16);
  const std::array<uint8_t, 3> left{200, 40, 100}, right{20, 160, 60};
  Image image{size, size, std::vector<uint8_t>(static_cast<size_t>(size * size * 3))};
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      for (int c = 0; c < 3; ++c)
        image.rgb[static_cast<size_t>((y * size + x) * 3 + c)] = x < size / 2 ? left[c] : right[c];
  const auto v = encoder->encode(image);
  for (int q = 0; q < tokens; ++q) {
    const auto& colour = q % grid < grid / 2 ? left : right;
    for (int i = 0; i < dim; ++i) {
      const float x = v[static_cast<size_t>(q * dim + i)];
      const int own = i - q * slot;
      // The tiny pair stores its matrices in F16: about 3 decimal digits.
      if (own < 0 || own >= slot) {
        ASSERT_NEAR(x, 0.0f, 1e-3) << "token " << q << " writes outside its slot, dim " << i;
      } else if (own < 3) {
        ASSERT_NEAR(x, (colour[static_cast<size_t>(own)] / 255.0f - 0.5f) / 0.5f,
                    5e-3 * test::f16_product_error_scale())
            << "token " << q << " channel " << own;
      } else if (own == slot - 1) {
        ASSERT_NEAR(x, 1.0f, 1e-3) << "token " << q << " marker";
      } else {  // the halves split between patches, so every patch is flat: no AC term
        ASSERT_NEAR(x, 0.0f, 1e-3) << "token " << q << " frequency " << own;
      }
    }
  }
}
