#include <gtest/gtest.h>

#include <limits>

#include "prune/cell-geometry.h"
#include "prune/prune-test-scenes.h"
#include "prune/voxel-pruner.h"

namespace edgevln::prune {
namespace {

using test::depth_observation;
using test::kPi;
using test::wall_observation;
using test::yaw_pose;

constexpr int kGrid = 14;
constexpr int kTokens = kGrid * kGrid;
constexpr int kSize = 56;  // 4 x 4 pixels a cell
// HFOV 2 * atan(28 / 48) = 60.5°: two views 90° apart do not overlap.
const Intrinsics kCamera{48, 48, 28, 28};

std::vector<int> all_rows() {
  std::vector<int> rows(kTokens);
  for (int i = 0; i < kTokens; ++i) rows[static_cast<size_t>(i)] = i;
  return rows;
}

// Hand-made cell voxels: keys[i] given, all valid.
CellVoxels cells_with_keys(const std::vector<int64_t>& keys) {
  CellVoxels c;
  c.keys = keys;
  c.valid.assign(keys.size(), true);
  return c;
}

TEST(VoxelPruner, StaticCameraPrunesAndDropsOlderFrames) {
  // The same wall 3 m ahead seen at steps 0, 4, 8, 12 (one bucket of K = 16): only the most
  // recent frame keeps its tokens; the others keep 0 < θ and are dropped.
  const CellVoxels c = compute_cell_voxels(
      wall_observation(kSize, kSize, kCamera, yaw_pose(0, 1, 1.25, 1), 3.1f), kGrid, {});
  const std::vector<MemoryFrame> frames{{0, &c}, {4, &c}, {8, &c}, {12, &c}};
  const PruneResult r = prune_memory(frames, PruneOptions{});
  ASSERT_EQ(r.kept_rows.size(), 4u);
  for (int f = 0; f < 3; ++f) {
    EXPECT_TRUE(r.dropped[static_cast<size_t>(f)]) << f;
    EXPECT_TRUE(r.kept_rows[static_cast<size_t>(f)].empty()) << f;
  }
  EXPECT_FALSE(r.dropped[3]);
  EXPECT_EQ(r.kept_rows[3], all_rows());
  EXPECT_EQ(r.stats.tokens_in, 4 * kTokens);
  EXPECT_EQ(r.stats.tokens_kept, kTokens);
  EXPECT_EQ(r.stats.frames_in, 4);
  EXPECT_EQ(r.stats.frames_dropped, 3);
}

TEST(VoxelPruner, PartialOverlapPrunesWithoutDropping) {
  // The newer frame has depth only in its left half (right half reads 0): the older frame
  // loses its left-half tokens (98 of 196 = 0.5 >= θ) and keeps its right half.
  const Pose pose = yaw_pose(0, 0, 1.25, 0);
  const CellVoxels older =
      compute_cell_voxels(wall_observation(kSize, kSize, kCamera, pose, 3.1f), kGrid, {});
  const CellVoxels newer =
      compute_cell_voxels(depth_observation(kSize, kSize, kCamera, pose,
                                            [](int u, int) { return u < kSize / 2 ? 3.1f : 0.0f; }),
                          kGrid, {});
  const PruneResult r = prune_memory({{2, &older}, {3, &newer}}, PruneOptions{});
  EXPECT_FALSE(r.dropped[0]);
  std::vector<int> right_half;
  for (int row = 0; row < kGrid; ++row)
    for (int col = kGrid / 2; col < kGrid; ++col) right_half.push_back(row * kGrid + col);
  EXPECT_EQ(r.kept_rows[0], right_half);
  EXPECT_EQ(r.kept_rows[1], all_rows());  // its no-voxel tokens survive too
  EXPECT_EQ(r.stats.tokens_kept, kTokens + kTokens / 2);

  // With θ above one half the older frame is dropped.
  PruneOptions strict;
  strict.min_kept_fraction = 0.6f;
  const PruneResult s = prune_memory({{2, &older}, {3, &newer}}, strict);
  EXPECT_TRUE(s.dropped[0]);
  EXPECT_EQ(s.stats.tokens_kept, kTokens);
  EXPECT_EQ(s.stats.frames_dropped, 1);
}

TEST(VoxelPruner, TurningNinetyDegreesToNewSurfacesPrunesNothing) {
  // Camera at (2, 1.25, 2): facing -z, then after a 90° left turn facing -x, then 90° more
  // facing +z; each sees a wall 1.9 m away that the others never saw.
  std::vector<CellVoxels> cells;
  for (int i = 0; i < 3; ++i)
    cells.push_back(compute_cell_voxels(
        wall_observation(kSize, kSize, kCamera, yaw_pose(i * kPi / 2, 2, 1.25, 2), 1.9f), kGrid,
        {}));
  const PruneResult r = prune_memory({{0, &cells[0]}, {1, &cells[1]}, {2, &cells[2]}}, {});
  for (size_t f = 0; f < 3; ++f) {
    EXPECT_FALSE(r.dropped[f]);
    EXPECT_EQ(r.kept_rows[f], all_rows()) << f;
  }
  EXPECT_EQ(r.stats.tokens_kept, 3 * kTokens);
}

TEST(VoxelPruner, FramesInDifferentBucketsAreNotPrunedAgainstEachOther) {
  const CellVoxels c = compute_cell_voxels(
      wall_observation(kSize, kSize, kCamera, yaw_pose(0.3, -1, 1.25, 4), 2.7f), kGrid, {});
  // K = 16: steps 15 and 16 fall in buckets 0 and 1, steps 16 and 31 share bucket 1.
  const PruneResult r = prune_memory({{15, &c}, {16, &c}, {31, &c}, {32, &c}}, {});
  EXPECT_FALSE(r.dropped[0]);
  EXPECT_EQ(r.kept_rows[0], all_rows());
  EXPECT_TRUE(r.dropped[1]);  // step 31 is in its bucket and more recent
  EXPECT_EQ(r.kept_rows[2], all_rows());
  EXPECT_EQ(r.kept_rows[3], all_rows());
  EXPECT_EQ(r.stats.tokens_kept, 3 * kTokens);

  PruneOptions k8;
  k8.bucket_steps = 8;  // now every frame is alone in its bucket
  EXPECT_EQ(prune_memory({{15, &c}, {16, &c}, {31, &c}, {32, &c}}, k8).stats.tokens_kept,
            4 * kTokens);
}

// The pipelined driver prunes a window's memory run by run as the runs become final.
TEST(VoxelPruner, IndependentRunsPruneAsTheWholeDoes) {
  const CellVoxels a = compute_cell_voxels(
      wall_observation(kSize, kSize, kCamera, yaw_pose(0.3, -1, 1.25, 4), 2.7f), kGrid, {});
  const CellVoxels b = compute_cell_voxels(
      wall_observation(kSize, kSize, kCamera, yaw_pose(0.0, -1, 1.25, 4), 2.7f), kGrid, {});
  const std::vector<int> steps = {0, 8, 16, 24, 32, 40, 48, 56};
  const std::vector<const CellVoxels*> cells = {&a, &b, &a, &a, &b, &a, &b, &b};
  EXPECT_EQ(independent_runs(steps, {}), (std::vector<size_t>{2, 4, 6, 8}));
  EXPECT_EQ(independent_runs({0, 4, 8, 12, 16, 20, 24, 28}, {}), (std::vector<size_t>{4, 8}));
  PruneOptions off;
  off.enabled = false;
  EXPECT_EQ(independent_runs({0, 4, 8}, off), (std::vector<size_t>{1, 2, 3}));
  EXPECT_TRUE(independent_runs({}, {}).empty());

  std::vector<MemoryFrame> frames;
  for (size_t f = 0; f < steps.size(); ++f) frames.push_back({steps[f], cells[f]});
  const PruneResult whole = prune_memory(frames, {});
  EXPECT_GT(whole.stats.tokens_in, whole.stats.tokens_kept) << "the runs must prune something";
  PruneStats summed;
  size_t begin = 0;
  for (size_t end : independent_runs(steps, {})) {
    const PruneResult run =
        prune_memory(std::vector<MemoryFrame>(frames.begin() + static_cast<std::ptrdiff_t>(begin),
                                              frames.begin() + static_cast<std::ptrdiff_t>(end)),
                     {});
    for (size_t f = begin; f < end; ++f) {
      EXPECT_EQ(run.kept_rows[f - begin], whole.kept_rows[f]) << "frame " << f;
      EXPECT_EQ(run.dropped[f - begin], whole.dropped[f]) << "frame " << f;
    }
    add_stats(summed, run.stats);
    begin = end;
  }
  EXPECT_EQ(summed.tokens_kept, whole.stats.tokens_kept);
  EXPECT_EQ(summed.tokens_in, whole.stats.tokens_in);
  EXPECT_EQ(summed.frames_dropped, whole.stats.frames_dropped);
}

TEST(VoxelPruner, InvalidDepthAndMissingPoseKeepTokens) {
  const Pose pose = yaw_pose(0, 0, 1.25, 0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // Rows of cells alternate zero, NaN and beyond-range depth.
  const Observation invalid = depth_observation(kSize, kSize, kCamera, pose, [&](int, int v) {
    const int row = v / 4;
    return row % 3 == 0 ? 0.0f : (row % 3 == 1 ? nan : 25.0f);
  });
  const CellVoxels a = compute_cell_voxels(invalid, kGrid, {});
  Observation no_pose = wall_observation(kSize, kSize, kCamera, pose, 3.1f);
  no_pose.has_pose = false;
  const CellVoxels b = compute_cell_voxels(no_pose, kGrid, {});
  const PruneResult r = prune_memory({{0, &a}, {1, &a}, {2, &b}, {3, &b}}, {});
  for (size_t f = 0; f < 4; ++f) {
    EXPECT_FALSE(r.dropped[f]);
    EXPECT_EQ(r.kept_rows[f], all_rows()) << f;
  }
  EXPECT_EQ(r.stats.tokens_kept, r.stats.tokens_in);
}

TEST(VoxelPruner, CellsOfOneFrameSharingAVoxelAllSurvive) {
  // One frame whose four tokens share one voxel keeps all four; an older frame in the same
  // voxel loses its token.
  const CellVoxels newer = cells_with_keys({7, 7, 7, 7});
  const CellVoxels older = cells_with_keys({7, 8, 9, 10});
  const PruneResult r = prune_memory({{0, &older}, {1, &newer}}, {});
  EXPECT_EQ(r.kept_rows[1], (std::vector<int>{0, 1, 2, 3}));
  EXPECT_EQ(r.kept_rows[0], (std::vector<int>{1, 2, 3}));
}

TEST(VoxelPruner, DroppedFrameDoesNotPruneOlderFrames) {
  // newest C holds voxels 0..9; B repeats 0..8 and adds 100, keeps 1/10 < θ and is dropped;
  // A holds 100 and 200..208. B is gone, so A's token in voxel 100 is the most recent
  // surviving one and stays (docs/pruning.md: "most recent surviving token").
  const CellVoxels c = cells_with_keys({0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  const CellVoxels b = cells_with_keys({0, 1, 2, 3, 4, 5, 6, 7, 8, 100});
  const CellVoxels a = cells_with_keys({100, 200, 201, 202, 203, 204, 205, 206, 207, 208});
  const PruneResult r = prune_memory({{0, &a}, {1, &b}, {2, &c}}, {});
  EXPECT_TRUE(r.dropped[1]);
  EXPECT_FALSE(r.dropped[0]);
  EXPECT_EQ(r.kept_rows[0].size(), 10u);
  EXPECT_EQ(r.stats.tokens_kept, 20);
  EXPECT_EQ(r.stats.frames_dropped, 1);
}

TEST(VoxelPruner, ThresholdIsStrictAndZeroNeverDrops) {
  // Older frame keeps exactly 1 of 4 = θ 0.25: not below θ, kept.
  const CellVoxels newer = cells_with_keys({1, 2, 3});
  const CellVoxels older = cells_with_keys({1, 2, 3, 4});
  PruneResult r = prune_memory({{0, &older}, {1, &newer}}, {});
  EXPECT_FALSE(r.dropped[0]);
  EXPECT_EQ(r.kept_rows[0], (std::vector<int>{3}));
  PruneOptions zero;
  zero.min_kept_fraction = 0;
  r = prune_memory({{0, &newer}, {1, &newer}}, zero);
  EXPECT_FALSE(r.dropped[0]);
  EXPECT_TRUE(r.kept_rows[0].empty());
}

TEST(VoxelPruner, DisabledKeepsEverything) {
  const CellVoxels c = cells_with_keys({1, 2, 3});
  PruneOptions off;
  off.enabled = false;
  const PruneResult r = prune_memory({{0, &c}, {1, &c}}, off);
  EXPECT_EQ(r.stats.tokens_in, 6);
  EXPECT_EQ(r.stats.tokens_kept, 6);
  EXPECT_EQ(r.kept_rows[0], (std::vector<int>{0, 1, 2}));
}

TEST(VoxelPruner, EmptyInputAndDeterminism) {
  const PruneResult e = prune_memory({}, {});
  EXPECT_EQ(e.stats.frames_in, 0);
  EXPECT_EQ(e.stats.tokens_in, 0);
  const CellVoxels a = cells_with_keys({5, 6, 7, 8});
  const CellVoxels b = cells_with_keys({8, 7, 1, 2});
  const PruneResult r1 = prune_memory({{0, &a}, {3, &b}}, {});
  const PruneResult r2 = prune_memory({{0, &a}, {3, &b}}, {});
  EXPECT_EQ(r1.kept_rows, r2.kept_rows);
  EXPECT_EQ(r1.kept_rows[0], (std::vector<int>{0, 1}));
}

TEST(VoxelPruner, Errors) {
  const CellVoxels c = cells_with_keys({1, 2});
  CellVoxels mismatched = c;
  mismatched.valid.pop_back();
  EXPECT_THROW(prune_memory({{0, nullptr}}, {}), Error);
  EXPECT_THROW(prune_memory({{0, &mismatched}}, {}), Error);
  EXPECT_THROW(prune_memory({{4, &c}, {3, &c}}, {}), Error);
  EXPECT_THROW(prune_memory({{-1, &c}}, {}), Error);
  PruneOptions bad;
  bad.bucket_steps = 0;
  EXPECT_THROW(prune_memory({{0, &c}}, bad), Error);
  bad = PruneOptions{};
  bad.min_kept_fraction = 1.5f;
  EXPECT_THROW(prune_memory({{0, &c}}, bad), Error);
}

}  // namespace
}  // namespace edgevln::prune
