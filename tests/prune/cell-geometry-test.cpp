#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "prune/cell-geometry.h"
#include "prune/prune-test-scenes.h"

namespace edgevln::prune {
namespace {

using test::depth_observation;
using test::kPi;
using test::wall_observation;
using test::yaw_pose;

// 4 x 4 depth image, 2 x 2 token grid: cell columns [0, 2) and [2, 4), centres at pixel
// coordinates x = 1 and x = 3 (pixel u spans [u, u + 1)); rows likewise. fx = fy = 2 and
// cx = cy = 2, so the centres are half a focal length off the axis: X = -+0.5 d, Y = +-0.5 d.
const Intrinsics kSmall{2, 2, 2, 2};

VoxelIndex voxel(const CellVoxels& c, size_t cell) {
  EXPECT_TRUE(c.valid[cell]) << "cell " << cell;
  return unpack_voxel_key(c.keys[cell]);
}

void expect_voxel(const CellVoxels& c, size_t cell, int x, int y, int z) {
  const VoxelIndex v = voxel(c, cell);
  EXPECT_EQ(v.x, x) << "cell " << cell;
  EXPECT_EQ(v.y, y) << "cell " << cell;
  EXPECT_EQ(v.z, z) << "cell " << cell;
}

TEST(CellGeometry, HandComputedVoxelsIdentityPose) {
  // Depth 1.8 everywhere. Camera-frame points (X, Y, Z):
  //   cell 0 (row 0, col 0): X = (1 - 2)/2 * 1.8 = -0.9, Y = -(1 - 2)/2 * 1.8 = +0.9, Z = -1.8
  //   cell 1 (row 0, col 1): X = +0.9, Y = +0.9;  cell 2 (row 1, col 0): X = -0.9, Y = -0.9
  //   cell 3 (row 1, col 1): X = +0.9, Y = -0.9
  // Identity pose: world = camera. Voxel 0.25: floor(-0.9/0.25 = -3.6) = -4,
  // floor(0.9/0.25 = 3.6) = 3, floor(-1.8/0.25 = -7.2) = -8.
  const Observation o = wall_observation(4, 4, kSmall, Pose{}, 1.8f);
  const CellVoxels c = compute_cell_voxels(o, 2, PruneOptions{});
  ASSERT_EQ(c.size(), 4u);
  expect_voxel(c, 0, -4, 3, -8);
  expect_voxel(c, 1, 3, 3, -8);
  expect_voxel(c, 2, -4, -4, -8);
  expect_voxel(c, 3, 3, -4, -8);
  EXPECT_FLOAT_EQ(c.depth_m[0], 1.8f);
}

TEST(CellGeometry, HandComputedVoxelsYaw90AndTranslation) {
  // Yaw 90° (facing world -x) at (1, 1.25, 2): rows [0 0 1 1], [0 1 0 1.25], [-1 0 0 2], so
  // world = (Z + 1, Y + 1.25, -X + 2).
  //   cell 0: (-0.9, 0.9, -1.8) -> (-0.8, 2.15, 2.9) -> floor(-3.2, 8.6, 11.6) = (-4, 8, 11)
  //   cell 1: ( 0.9, 0.9, -1.8) -> (-0.8, 2.15, 1.1) -> floor(-3.2, 8.6, 4.4)  = (-4, 8, 4)
  //   cell 2: (-0.9,-0.9, -1.8) -> (-0.8, 0.35, 2.9) -> floor(-3.2, 1.4, 11.6) = (-4, 1, 11)
  //   cell 3: ( 0.9,-0.9, -1.8) -> (-0.8, 0.35, 1.1) -> floor(-3.2, 1.4, 4.4)  = (-4, 1, 4)
  const Observation o = wall_observation(4, 4, kSmall, yaw_pose(kPi / 2, 1, 1.25, 2), 1.8f);
  const CellVoxels c = compute_cell_voxels(o, 2, PruneOptions{});
  expect_voxel(c, 0, -4, 8, 11);
  expect_voxel(c, 1, -4, 8, 4);
  expect_voxel(c, 2, -4, 1, 11);
  expect_voxel(c, 3, -4, 1, 4);
}

TEST(CellGeometry, VoxelSizeScalesIndices) {
  // Same identity scene, 0.5 m voxels: floor(-1.8) = -2, floor(1.8) = 1, floor(-3.6) = -4.
  PruneOptions opt;
  opt.voxel_size_m = 0.5f;
  const CellVoxels c = compute_cell_voxels(wall_observation(4, 4, kSmall, Pose{}, 1.8f), 2, opt);
  expect_voxel(c, 0, -2, 1, -4);
  expect_voxel(c, 3, 1, -2, -4);
}

TEST(CellGeometry, CellBoundsAndRowMajorOrder) {
  // 640 px over 14 cells: floor(c * 640 / 14).
  EXPECT_EQ(cell_begin(0, 14, 640), 0);
  EXPECT_EQ(cell_begin(1, 14, 640), 45);
  EXPECT_EQ(cell_begin(7, 14, 640), 320);
  EXPECT_EQ(cell_begin(13, 14, 640), 594);
  EXPECT_EQ(cell_begin(14, 14, 640), 640);
  // Depth grows with the column only in the right half; the cells of column 1 must differ
  // from those of column 0 and token index = row * grid + col.
  const Observation o =
      depth_observation(4, 4, kSmall, Pose{}, [](int u, int) { return u < 2 ? 1.8f : 3.3f; });
  const CellVoxels c = compute_cell_voxels(o, 2, PruneOptions{});
  EXPECT_FLOAT_EQ(c.depth_m[0], 1.8f);
  EXPECT_FLOAT_EQ(c.depth_m[1], 3.3f);
  EXPECT_FLOAT_EQ(c.depth_m[2], 1.8f);
  EXPECT_FLOAT_EQ(c.depth_m[3], 3.3f);
  // Cell 1 at 3.3: X = 1.65 -> 6, Y = 1.65 -> 6, Z = -3.3 -> floor(-13.2) = -14.
  expect_voxel(c, 1, 6, 6, -14);
}

TEST(CellGeometry, EvenCountMedianTakesLowerMiddle) {
  std::vector<float> four{1.0f, 4.0f, 2.0f, 3.0f};
  EXPECT_FLOAT_EQ(lower_median(&four), 2.0f);
  std::vector<float> three{3.0f, 1.0f, 2.0f};
  EXPECT_FLOAT_EQ(lower_median(&three), 2.0f);
  std::vector<float> none;
  EXPECT_TRUE(std::isnan(lower_median(&none)));

  // Cell 0 of the 4 x 4 image holds pixels (0,0)=1.0 (1,0)=4.0 (0,1)=2.0 (1,1)=3.0: its
  // median is 2.0 (not 2.5), so cell 0 back-projects at d = 2: X = -1, Y = 1, Z = -2,
  // voxel (floor(-4) = -4, floor(4) = 4, floor(-8) = -8).
  const float cell0[2][2] = {{1.0f, 4.0f}, {2.0f, 3.0f}};
  const Observation o = depth_observation(
      4, 4, kSmall, Pose{}, [&](int u, int v) { return u < 2 && v < 2 ? cell0[v][u] : 5.0f; });
  const CellVoxels c = compute_cell_voxels(o, 2, PruneOptions{});
  EXPECT_FLOAT_EQ(c.depth_m[0], 2.0f);
  expect_voxel(c, 0, -4, 4, -8);
}

TEST(CellGeometry, InvalidDepthGivesNoVoxel) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  // Cell 0 all zero, cell 1 all NaN, cell 2 beyond range (11 m > 10 m), cell 3 mixed: only
  // its 10.0 reading (exactly max_depth, valid) counts.
  const Observation o = depth_observation(4, 4, kSmall, Pose{}, [&](int u, int v) {
    const int cell = (v / 2) * 2 + u / 2;
    if (cell == 0) return 0.0f;
    if (cell == 1) return nan;
    if (cell == 2) return 11.0f;
    return u == 2 && v == 2 ? 10.0f : (u == 3 && v == 2 ? inf : -1.0f);
  });
  const CellVoxels c = compute_cell_voxels(o, 2, PruneOptions{});
  EXPECT_FALSE(c.valid[0]);
  EXPECT_FALSE(c.valid[1]);
  EXPECT_FALSE(c.valid[2]);
  EXPECT_TRUE(std::isnan(c.depth_m[2]));
  ASSERT_TRUE(c.valid[3]);
  EXPECT_FLOAT_EQ(c.depth_m[3], 10.0f);
}

TEST(CellGeometry, MissingPoseDepthOrIntrinsicsGivesNoVoxel) {
  const Observation good = wall_observation(4, 4, kSmall, Pose{}, 1.8f);
  const auto none_valid = [](const CellVoxels& c) {
    for (bool v : c.valid)
      if (v) return false;
    return c.size() == 4;
  };
  Observation o = good;
  o.has_pose = false;
  EXPECT_TRUE(none_valid(compute_cell_voxels(o, 2, PruneOptions{})));
  o = good;
  o.has_depth = false;
  EXPECT_TRUE(none_valid(compute_cell_voxels(o, 2, PruneOptions{})));
  o = good;
  o.intrinsics.fx = 0;
  EXPECT_TRUE(none_valid(compute_cell_voxels(o, 2, PruneOptions{})));
  o = good;
  o.camera_to_world.m[3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(none_valid(compute_cell_voxels(o, 2, PruneOptions{})));
  PruneOptions off;
  off.enabled = false;
  EXPECT_TRUE(none_valid(compute_cell_voxels(good, 2, off)));
}

TEST(CellGeometry, ImageSmallerThanGridLeavesEmptyCellsWithoutVoxel) {
  // 2 x 2 image over a 4 x 4 grid: cells with an empty pixel range get no voxel.
  const Observation o = wall_observation(2, 2, Intrinsics{1, 1, 1, 1}, Pose{}, 2.0f);
  const CellVoxels c = compute_cell_voxels(o, 4, PruneOptions{});
  ASSERT_EQ(c.size(), 16u);
  int valid = 0;
  for (bool v : c.valid) valid += v ? 1 : 0;
  EXPECT_EQ(valid, 4);  // rows/cols 1 and 3 each hold one pixel; 0 and 2 are empty
  EXPECT_FALSE(c.valid[0]);
  EXPECT_TRUE(c.valid[5]);
}

TEST(CellGeometry, Errors) {
  const Observation good = wall_observation(4, 4, kSmall, Pose{}, 1.8f);
  EXPECT_THROW(compute_cell_voxels(good, 0, PruneOptions{}), Error);
  EXPECT_THROW(compute_cell_voxels(good, -3, PruneOptions{}), Error);
  Observation o = good;
  o.depth.width = 0;
  EXPECT_THROW(compute_cell_voxels(o, 2, PruneOptions{}), Error);
  o = good;
  o.depth.metres.pop_back();
  EXPECT_THROW(compute_cell_voxels(o, 2, PruneOptions{}), Error);
  PruneOptions bad;
  bad.voxel_size_m = 0;
  EXPECT_THROW(compute_cell_voxels(good, 2, bad), Error);
  bad = PruneOptions{};
  bad.max_depth_m = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(compute_cell_voxels(good, 2, bad), Error);
  try {
    compute_cell_voxels(good, 0, PruneOptions{});
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("grid"), std::string::npos) << e.what();
  }
}

TEST(CellGeometry, KeyPackingRoundTripsAndRejectsFarPoints) {
  for (const VoxelIndex v : {VoxelIndex{0, 0, 0}, VoxelIndex{-1, 2, -3},
                             VoxelIndex{-kVoxelIndexLimit, kVoxelIndexLimit - 1, 7}})
    EXPECT_EQ(unpack_voxel_key(pack_voxel_key(v)), v);
  EXPECT_NE(pack_voxel_key({1, 0, 0}), pack_voxel_key({0, 1, 0}));
  EXPECT_NE(pack_voxel_key({-1, 0, 0}), pack_voxel_key({0, 0, -1}));
  EXPECT_THROW(pack_voxel_key({kVoxelIndexLimit, 0, 0}), Error);
  VoxelIndex out;
  const double far[3] = {1e9, 0, 0};
  EXPECT_FALSE(voxel_of_point(far, 0.25, &out));
  const double near[3] = {-0.01, 0.0, 0.26};
  ASSERT_TRUE(voxel_of_point(near, 0.25, &out));
  EXPECT_EQ(out, (VoxelIndex{-1, 0, 1}));
}

}  // namespace
}  // namespace edgevln::prune
