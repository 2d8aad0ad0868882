#include <gtest/gtest.h>

#include <cmath>

#include "sim/geodesic.h"

namespace edgevln::sim {
namespace {

NavGrid open_grid(int w, int h, double cell) {
  return NavGrid(w, h, cell, {0, 0},
                 std::vector<uint8_t>(static_cast<size_t>(w) * static_cast<size_t>(h), 1));
}

TEST(Geodesic, StraightLineInTheOpenIsEuclidean) {
  const NavGrid g = open_grid(40, 40, 0.1);
  const DistanceField f(g, {0.55, 0.55});
  EXPECT_NEAR(f.distance({3.55, 2.55}), std::hypot(3.0, 2.0), 1e-9);
}

TEST(Geodesic, EightAndSixteenNeighbourStencils) {
  const NavGrid g = open_grid(20, 20, 1.0);
  // From cell (0,0) to cell (10,5): 8-neighbour = 5 diagonals + 5 straight; 16-neighbour =
  // 5 knight moves = exact.
  const DistanceField f8(g, {0.5, 0.5}, Connectivity::Eight);
  const DistanceField f16(g, {0.5, 0.5}, Connectivity::Sixteen);
  EXPECT_NEAR(f8.at_cell(10, 5), 5 * std::sqrt(2.0) + 5, 1e-9);
  EXPECT_NEAR(f16.at_cell(10, 5), 5 * std::sqrt(5.0), 1e-9);
  EXPECT_NEAR(f16.at_cell(7, 0), 7.0, 1e-9);
}

TEST(Geodesic, LShapedCorridorNoCornerCutting) {
  // A one-cell corridor along j = 0 to i = 9, then up along i = 9 to j = 9.
  std::vector<uint8_t> free(100, 0);
  for (int i = 0; i < 10; ++i) free[static_cast<size_t>(i)] = 1;
  for (int j = 0; j < 10; ++j) free[static_cast<size_t>(j * 10 + 9)] = 1;
  const NavGrid g(10, 10, 0.1, {0, 0}, free);
  const DistanceField f(g, {0.05, 0.05});
  EXPECT_NEAR(f.at_cell(9, 0), 0.9, 1e-9);
  EXPECT_NEAR(f.at_cell(9, 9), 1.8, 1e-9);
  EXPECT_NEAR(f.distance({0.95, 0.95}), 1.8, 1e-9);  // no line of sight: grid distance
  const std::vector<Vec2> path = f.path_from({0.95, 0.95});
  ASSERT_EQ(path.size(), 19u);
  EXPECT_NEAR(path.back().x, 0.05, 1e-9);
}

TEST(Geodesic, WallWithAGap) {
  // 1 m x 0.6 m grid of 0.1 m cells, a wall at i = 5 except the row j = 0.
  std::vector<uint8_t> free(60, 1);
  for (int j = 1; j < 6; ++j) free[static_cast<size_t>(j * 10 + 5)] = 0;
  const NavGrid g(10, 6, 0.1, {0, 0}, free);
  const DistanceField f(g, {0.15, 0.55});  // cell (1, 5)
  // Every path must stand on the gap cell (5, 0): no move may sweep a wall cell. So the
  // Euclidean distance through that cell centre bounds the 16-neighbour distance below; the
  // 8-neighbour distance bounds it above.
  const double lower = 0.1 * (std::hypot(4.0, 5.0) + std::hypot(3.0, 5.0));
  const double d16 = f.at_cell(8, 5);
  EXPECT_GE(d16, lower - 1e-9);
  // 8-neighbour, counted by hand: (1,5)->(4,0) 3 diagonals + 2 straight; (4,0)->(6,0) 2
  // straight (diagonals into or out of the gap would cut the wall's corner); (6,0)->(8,5) 2
  // diagonals + 3 straight.
  const DistanceField f8(g, {0.15, 0.55}, Connectivity::Eight);
  EXPECT_NEAR(f8.at_cell(8, 5), 0.1 * (5 * std::sqrt(2.0) + 7), 1e-9);
  EXPECT_LT(d16, f8.at_cell(8, 5));
}

TEST(Geodesic, UnreachableIsInfinite) {
  std::vector<uint8_t> free(100, 1);
  for (int j = 0; j < 10; ++j) free[static_cast<size_t>(j * 10 + 5)] = 0;
  const NavGrid g(10, 10, 0.1, {0, 0}, free);
  const DistanceField f(g, {0.15, 0.15});
  EXPECT_EQ(f.distance({0.85, 0.15}), DistanceField::kUnreachable);
}

}  // namespace
}  // namespace edgevln::sim
