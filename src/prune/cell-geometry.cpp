#include "prune/cell-geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace edgevln::prune {
namespace {

constexpr int kKeyBits = 21;
constexpr uint64_t kKeyMask = (uint64_t{1} << kKeyBits) - 1;

bool finite_positive(float v) {
  return std::isfinite(v) && v > 0;
}

void check_depth(const DepthImage& d) {
  if (d.width <= 0 || d.height <= 0)
    throw Error("Observation.depth: size " + std::to_string(d.width) + "x" +
                std::to_string(d.height) + " with has_depth set, expected width and height > 0");
  const size_t expected = static_cast<size_t>(d.width) * static_cast<size_t>(d.height);
  if (d.metres.size() != expected)
    throw Error("Observation.depth.metres: " + std::to_string(d.metres.size()) +
                " values, expected width x height = " + std::to_string(expected));
}

}  // namespace

void check_prune_options(const PruneOptions& o) {
  if (!(std::isfinite(o.voxel_size_m) && o.voxel_size_m > 0))
    throw Error("PruneOptions.voxel_size_m: got " + std::to_string(o.voxel_size_m) +
                ", expected a finite size > 0 metres");
  if (!(std::isfinite(o.max_depth_m) && o.max_depth_m > 0))
    throw Error("PruneOptions.max_depth_m: got " + std::to_string(o.max_depth_m) +
                ", expected a finite depth > 0 metres");
  if (o.bucket_steps <= 0)
    throw Error("PruneOptions.bucket_steps: got " + std::to_string(o.bucket_steps) +
                ", expected K > 0 steps");
  if (!(o.min_kept_fraction >= 0 && o.min_kept_fraction <= 1))
    throw Error("PruneOptions.min_kept_fraction: got " + std::to_string(o.min_kept_fraction) +
                ", expected θ in [0, 1]");
}

int64_t pack_voxel_key(const VoxelIndex& index) {
  for (int c : {index.x, index.y, index.z})
    if (c < -kVoxelIndexLimit || c >= kVoxelIndexLimit)
      throw Error("prune::pack_voxel_key: voxel index component " + std::to_string(c) +
                  " outside [-2^20, 2^20)");
  // Offset each component to [0, 2^21) so the packing is a bijection on the range.
  const auto field = [](int c) { return static_cast<uint64_t>(c + kVoxelIndexLimit) & kKeyMask; };
  return static_cast<int64_t>((field(index.x) << (2 * kKeyBits)) | (field(index.y) << kKeyBits) |
                              field(index.z));
}

VoxelIndex unpack_voxel_key(int64_t key) {
  const auto bits = static_cast<uint64_t>(key);
  const auto component = [](uint64_t field) {
    return static_cast<int>(field & kKeyMask) - kVoxelIndexLimit;
  };
  return {component(bits >> (2 * kKeyBits)), component(bits >> kKeyBits), component(bits)};
}

bool voxel_of_point(const double world[3], double voxel_size_m, VoxelIndex* out) {
  int c[3];
  for (int i = 0; i < 3; ++i) {
    const double f = std::floor(world[i] / voxel_size_m);
    // Also rejects NaN and infinities: the comparisons are false for NaN.
    if (!(f >= -kVoxelIndexLimit && f < kVoxelIndexLimit)) return false;
    c[i] = static_cast<int>(f);
  }
  *out = {c[0], c[1], c[2]};
  return true;
}

bool valid_depth(float metres, float max_depth_m) {
  return std::isfinite(metres) && metres > 0 && metres <= max_depth_m;
}

float lower_median(std::vector<float>* values) {
  if (values->empty()) return std::numeric_limits<float>::quiet_NaN();
  // Lower middle: index (n - 1) / 2 of the sorted values.
  const auto mid = values->begin() + static_cast<std::ptrdiff_t>((values->size() - 1) / 2);
  std::nth_element(values->begin(), mid, values->end());
  return *mid;
}

CellVoxels compute_cell_voxels(const Observation& observation, int grid,
                               const PruneOptions& options) {
  if (grid <= 0)
    throw Error("prune::compute_cell_voxels: grid " + std::to_string(grid) +
                ", expected a token grid side > 0 (StreamVLN: 14)");
  const size_t cells = static_cast<size_t>(grid) * static_cast<size_t>(grid);
  CellVoxels out;
  out.grid = grid;
  out.keys.assign(cells, 0);
  out.valid.assign(cells, false);
  out.depth_m.assign(cells, std::numeric_limits<float>::quiet_NaN());
  if (!options.enabled) return out;
  check_prune_options(options);
  if (!observation.has_depth) return out;
  const DepthImage& depth = observation.depth;
  check_depth(depth);
  const Intrinsics& k = observation.intrinsics;
  // Without a pose or a usable camera model no cell has a place in the world: keep all tokens.
  if (!observation.has_pose || !finite_positive(k.fx) || !finite_positive(k.fy) ||
      !std::isfinite(k.cx) || !std::isfinite(k.cy))
    return out;

  double m[16];
  for (int i = 0; i < 16; ++i) m[i] = observation.camera_to_world.m[i];
  const double voxel = options.voxel_size_m;
  std::vector<float> readings;
  for (int row = 0; row < grid; ++row) {
    const int v0 = cell_begin(row, grid, depth.height),
              v1 = cell_begin(row + 1, grid, depth.height);
    for (int col = 0; col < grid; ++col) {
      const int u0 = cell_begin(col, grid, depth.width),
                u1 = cell_begin(col + 1, grid, depth.width);
      readings.clear();
      for (int v = v0; v < v1; ++v) {
        const float* line = depth.metres.data() + static_cast<size_t>(v) * depth.width;
        for (int u = u0; u < u1; ++u)
          if (valid_depth(line[u], options.max_depth_m)) readings.push_back(line[u]);
      }
      if (readings.empty()) continue;  // no reading (or an empty cell when the image < grid)
      const size_t cell = static_cast<size_t>(row) * grid + col;
      const double d = lower_median(&readings);
      out.depth_m[cell] = static_cast<float>(d);
      // Cell centre in continuous pixel coordinates, where pixel u spans [u, u + 1) and its
      // centre is u + 0.5: the middle of the cell's pixel range [u0, u1).
      const double x = 0.5 * (u0 + u1), y = 0.5 * (v0 + v1);
      // Camera frame: -z forward, +x right, +y up; z-depth d puts the point at Z = -d.
      const double p[3] = {(x - k.cx) / k.fx * d, -(y - k.cy) / k.fy * d, -d};
      double world[3];
      for (int r = 0; r < 3; ++r)
        world[r] = m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3];
      VoxelIndex index;
      if (!voxel_of_point(world, voxel, &index)) continue;  // non-finite pose or far away
      out.keys[cell] = pack_voxel_key(index);
      out.valid[cell] = true;
    }
  }
  return out;
}

}  // namespace edgevln::prune
