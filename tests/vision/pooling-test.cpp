#include <gtest/gtest.h>

#include "vision/pooling.h"

namespace edgevln::vision {

// 3 -> 2 with align_corners=False: scale 1.5, sources 0.25 and 1.75.
TEST(Pooling, HandComputedThreeToTwo) {
  const auto w = bilinear_pooling_weights(3, 2);
  ASSERT_EQ(w.size(), 4u * 9u);
  // Output (0,0): rows 0/1 with 0.75/0.25, same for columns.
  const float expected00[9] = {0.5625f, 0.1875f, 0, 0.1875f, 0.0625f, 0, 0, 0, 0};
  for (int i = 0; i < 9; ++i) EXPECT_FLOAT_EQ(w[i], expected00[i]) << i;
  // Output (1,1): rows/columns 1/2 with 0.25/0.75.
  const float expected11[9] = {0, 0, 0, 0, 0.0625f, 0.1875f, 0, 0.1875f, 0.5625f};
  for (int i = 0; i < 9; ++i) EXPECT_FLOAT_EQ(w[27 + i], expected11[i]) << i;
}

TEST(Pooling, RowMajorTokensOfALinearRamp) {
  // Token value = 10*row + col; bilinear resampling of a linear field samples it exactly.
  const int grid = 3, out = 2;
  std::vector<float> tokens;
  for (int r = 0; r < grid; ++r)
    for (int c = 0; c < grid; ++c) tokens.push_back(static_cast<float>(10 * r + c));
  const auto pooled = pool_tokens(tokens, grid, out, 1);
  EXPECT_FLOAT_EQ(pooled[0], 10 * 0.25f + 0.25f);  // (row 0.25, col 0.25)
  EXPECT_FLOAT_EQ(pooled[1], 10 * 0.25f + 1.75f);  // row-major: second token is (0, 1)
  EXPECT_FLOAT_EQ(pooled[2], 10 * 1.75f + 0.25f);
  EXPECT_FLOAT_EQ(pooled[3], 10 * 1.75f + 1.75f);
}

TEST(Pooling, StreamVlnGridIs27To14WithUnitRows) {
  const auto w = bilinear_pooling_weights(27, 14);
  ASSERT_EQ(w.size(), 196u * 729u);
  for (int o = 0; o < 196; ++o) {
    double sum = 0;
    for (int i = 0; i < 729; ++i) sum += w[static_cast<size_t>(o) * 729 + i];
    EXPECT_NEAR(sum, 1.0, 1e-6) << o;
  }
  // First source index 27/14*0.5-0.5 = 0.464: rows 0 and 1, never a clamp artefact.
  EXPECT_NEAR(w[0], (1 - 0.4642857f) * (1 - 0.4642857f), 1e-6);
}

TEST(Pooling, SameSizeIsIdentityAndClampsAtTheEdge) {
  const auto w = bilinear_pooling_weights(4, 4);
  for (int o = 0; o < 16; ++o)
    for (int i = 0; i < 16; ++i) EXPECT_FLOAT_EQ(w[o * 16 + i], o == i ? 1.0f : 0.0f);
  const auto one = bilinear_pooling_weights(5, 1);  // centre sample of a 5-grid
  EXPECT_FLOAT_EQ(one[2 * 5 + 2], 1.0f);
}

}  // namespace edgevln::vision
