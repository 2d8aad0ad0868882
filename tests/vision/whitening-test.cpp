#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "model/gguf-file.h"
#include "sim/random.h"
#include "test-support.h"
#include "vision/projector-whitening.h"

namespace edgevln::vision {
namespace {

// Mean and covariance (dim x dim) of row-major rows.
void moments(const std::vector<float>& rows, size_t dim, std::vector<double>* mean,
             std::vector<double>* covariance) {
  const size_t count = rows.size() / dim;
  mean->assign(dim, 0.0);
  covariance->assign(dim * dim, 0.0);
  for (size_t r = 0; r < count; ++r)
    for (size_t i = 0; i < dim; ++i) (*mean)[i] += rows[r * dim + i] / double(count);
  for (size_t r = 0; r < count; ++r)
    for (size_t i = 0; i < dim; ++i)
      for (size_t j = 0; j < dim; ++j)
        (*covariance)[i * dim + j] +=
            (rows[r * dim + i] - (*mean)[i]) * (rows[r * dim + j] - (*mean)[j]) / double(count - 1);
}

// Rows in 6 dimensions that vary along 4 independent directions with spreads 5, 1, 0.2 and
// 0.01, mixed and offset: a rank-4 covariance, far from white.
std::vector<float> correlated_rows(size_t count) {
  const double spread[4] = {5, 1, 0.2, 0.01};
  const double mix[6][4] = {{1, 0.5, 0, 0.1}, {0.2, 1, 0.3, 0}, {0, 0.4, 1, 0.2},
                            {0.3, 0, 0.5, 1}, {1, 1, 1, 1},     {0.5, -0.5, 0.25, -1}};
  sim::Rng rng(7);
  std::vector<float> rows;
  for (size_t r = 0; r < count; ++r) {
    double z[4];
    for (int k = 0; k < 4; ++k) z[k] = spread[k] * rng.uniform(-1.7320508, 1.7320508);
    for (int i = 0; i < 6; ++i) {
      double x = 3.0 - i;
      for (int k = 0; k < 4; ++k) x += mix[i][k] * z[k];
      rows.push_back(static_cast<float>(x));
    }
  }
  return rows;
}

TEST(ProjectorWhitening, WhitensTheDirectionsTheRowsVaryIn) {
  const auto rows = correlated_rows(4000);
  const ProjectorWhitening w = fit_projector_whitening(rows, 6, 0.5);
  EXPECT_EQ(w.directions, 4);
  EXPECT_NEAR(w.scale, 0.5 * std::sqrt(6.0 / 4.0), 1e-12);
  std::vector<double> mean, covariance;
  moments(apply_projector_whitening(w, rows), 6, &mean, &covariance);
  for (const double m : mean) EXPECT_NEAR(m, 0.0, 1e-4);
  // Covariance s^2 P, P the projection onto the 4 directions: its eigenvalues are s^2 (4
  // times) and 0, so P is idempotent and has trace 4.
  double trace = 0;
  for (size_t i = 0; i < 6; ++i) trace += covariance[i * 6 + i];
  EXPECT_NEAR(trace, 4 * w.scale * w.scale, 1e-3);
  const double s2 = w.scale * w.scale;
  for (size_t i = 0; i < 6; ++i)
    for (size_t j = 0; j < 6; ++j) {
      double pp = 0;
      for (size_t k = 0; k < 6; ++k) pp += covariance[i * 6 + k] * covariance[k * 6 + j] / s2;
      EXPECT_NEAR(pp, covariance[i * 6 + j], 1e-3) << i << "," << j;
    }

  EXPECT_THROW(fit_projector_whitening(rows, 7, 0.5), Error);
  EXPECT_THROW(fit_projector_whitening(std::vector<float>(6, 1.0f), 6, 0.5), Error);
  EXPECT_THROW(fit_projector_whitening(std::vector<float>(60, 1.0f), 6, 0.5), Error);
  EXPECT_THROW(fit_projector_whitening(rows, 6, 0.5, 1.0), Error);
}

// The rewritten file, through the real encoder, gives the whitened tokens of the original:
// the whitening folds into mm.2 exactly, and pooling commutes with it.
TEST(ProjectorWhitening, TheWhitenedFileEncodesWhitenedTokens) {
  const auto files = test::tiny_backbone();
  auto original = VisionEncoder::load(files.vision_path);
  const size_t dim = static_cast<size_t>(original->embedding_dim());
  sim::Rng rng(3);
  std::vector<Image> images;
  std::vector<float> rows;
  for (int k = 0; k < 24; ++k) {
    Image image{48, 36, std::vector<uint8_t>(48 * 36 * 3)};
    const int tint = rng.uniform_int(0, 255);
    for (size_t i = 0; i < image.rgb.size(); ++i)
      image.rgb[i] = static_cast<uint8_t>((tint + rng.uniform_int(0, 80) * (i % 3)) % 256);
    const auto tokens = original->encode(image);
    rows.insert(rows.end(), tokens.begin(), tokens.end());
    images.push_back(std::move(image));
  }
  const ProjectorWhitening w = fit_projector_whitening(rows, static_cast<int>(dim), 0.0625);
  EXPECT_GT(w.directions, 8);
  const std::string out = test::scratch_dir("whitening") + "/vision.gguf";
  std::filesystem::remove(out);
  write_whitened_vision(files.vision_path, w, out, "test fit");
  EXPECT_EQ(model::GgufFile(out).get_string("edgevln.vision.whitening"), "test fit");

  auto whitened = VisionEncoder::load(out);
  const auto expected = apply_projector_whitening(w, rows);
  double worst = 0, largest = 0;
  for (size_t k = 0; k < images.size(); ++k) {
    const auto tokens = whitened->encode(images[k]);
    for (size_t i = 0; i < tokens.size(); ++i) {
      worst = std::max(worst, std::abs(double(tokens[i]) - expected[k * tokens.size() + i]));
      largest = std::max(largest, std::abs(double(expected[k * tokens.size() + i])));
    }
  }
  // mm.2 is written in F32, but the original's F16 mm.2 rounded its input to F16 (ggml's F16
  // matrix product), and the whitening's gains magnify that difference: 0.2 % of the largest
  // (1.4 % where F16 products also accumulate in F16).
  EXPECT_LT(worst, 5e-3 * test::f16_product_error_scale() * largest) << "largest " << largest;

  ProjectorWhitening wrong = w;
  wrong.dim = static_cast<int>(dim) + 1;
  const std::string never = test::scratch_dir("whitening") + "/never.gguf";
  std::filesystem::remove(never);
  try {
    write_whitened_vision(files.vision_path, wrong, never, "wrong");
    ADD_FAILURE() << "wrote a whitening of the wrong size";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(files.vision_path), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(never));
}

}  // namespace
}  // namespace edgevln::vision
