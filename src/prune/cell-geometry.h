// Where each token of a frame sits in the world (for the EdgeVLN paper's voxel pruning): the
// frame's token grid (G x G cells over the whole image, as the vision path squash-resizes the
// full frame) is laid over the depth image; each cell's median valid depth back-projects the
// cell centre through the intrinsics and the camera-to-world pose, and the world point's
// integer voxel index is the cell's key. Cells without one ("no voxel") are never pruned.
// Conventions: docs/pruning.md.
#pragma once

#include <cstdint>
#include <vector>

#include "edgevln/edgevln.h"

namespace edgevln::prune {

// Integer voxel index floor(world / voxel_size) on each world axis.
struct VoxelIndex {
  int x = 0, y = 0, z = 0;
  bool operator==(const VoxelIndex& o) const { return x == o.x && y == o.y && z == o.z; }
};

// Each component is stored in 21 bits (two's complement offset), so indices must lie in
// [-2^20, 2^20): +-262 km at 0.25 m voxels. Farther points get no voxel.
constexpr int kVoxelIndexLimit = 1 << 20;
int64_t pack_voxel_key(const VoxelIndex& index);  // throws Error outside the range above
VoxelIndex unpack_voxel_key(int64_t key);

// The voxel holding a world point; false when a coordinate is not finite or out of range.
bool voxel_of_point(const double world[3], double voxel_size_m, VoxelIndex* out);

// Per token cell, row-major (token = row * grid + col).
struct CellVoxels {
  int grid = 0;
  std::vector<int64_t> keys;   // pack_voxel_key of the cell's voxel; 0 where !valid
  std::vector<bool> valid;     // false: no voxel (the token is never pruned)
  std::vector<float> depth_m;  // the cell's median valid depth; NaN where it has none
  size_t size() const { return keys.size(); }
};

// The side of a frame's square token grid: floor(sqrt(tokens_per_frame)).
inline int token_grid(int tokens_per_frame) {
  int grid = 0;
  while ((grid + 1) * (grid + 1) <= tokens_per_frame) ++grid;
  return grid;
}

// Pixel range [begin, end) of cell `index` of `grid` along an axis of `extent` pixels.
inline int cell_begin(int index, int grid, int extent) {
  return static_cast<int>(static_cast<int64_t>(index) * extent / grid);
}

// Whether a depth reading counts: finite, > 0 and <= max_depth_m.
bool valid_depth(float metres, float max_depth_m);

// Median of the values (reordered in place); an even count takes the LOWER middle value,
// so the median is always a real reading (docs/pruning.md). Empty input: NaN.
float lower_median(std::vector<float>* values);

// Cell voxels of one observation. Every cell is "no voxel" when pruning is disabled or the
// observation lacks depth, pose or usable intrinsics (fx or fy <= 0 or not finite). Throws
// Error for grid <= 0, invalid options, or a depth image whose size is 0 or whose data does
// not match width x height.
// Throws edgevln::Error naming the first option out of range (voxel size, depth limit, K, θ).
void check_prune_options(const PruneOptions& options);

CellVoxels compute_cell_voxels(const Observation& observation, int grid,
                               const PruneOptions& options);

}  // namespace edgevln::prune
