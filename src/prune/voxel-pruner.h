// Voxel pruning of re-injected memory frames (the EdgeVLN paper's rule): frames fall into
// temporal buckets p = floor(step / K); inside a bucket a token whose voxel is also seen by a
// more recent kept frame of that bucket is removed, and a frame keeping less than θ of its
// tokens is dropped. Tokens without a voxel always survive. Conventions and defaults:
// docs/pruning.md.
#pragma once

#include <vector>

#include "edgevln/edgevln.h"
#include "prune/cell-geometry.h"

namespace edgevln::prune {

struct MemoryFrame {
  int step = 0;                       // the frame's step index t in the episode
  const CellVoxels* cells = nullptr;  // its tokens' voxels; must outlive the call
};

struct PruneResult {
  std::vector<std::vector<int>>
      kept_rows;              // per frame: kept token rows, ascending; empty if dropped
  std::vector<bool> dropped;  // per frame: dropped entirely
  PruneStats stats;           // dropped frames count all their tokens as removed
};

// Frames must be in time order (non-decreasing steps >= 0; of two equal steps the later entry
// counts as the more recent). Pure and deterministic. When options.enabled is false every
// token is kept. Throws Error for a null `cells`, mismatched keys/valid sizes, steps out of
// order or negative, K <= 0, or θ outside [0, 1].
PruneResult prune_memory(const std::vector<MemoryFrame>& frames, const PruneOptions& options);

// Where the frames at `steps` (time order) split into runs that prune_memory decides
// independently of one another: the end index of each run. A frame's tokens depend only on the
// later frames of its temporal bucket, so a run is a bucket; each frame is its own run when
// pruning is off. Pruning the runs one by one gives what pruning them together gives.
std::vector<size_t> independent_runs(const std::vector<int>& steps, const PruneOptions& options);

// Adds the counts of `more` to `into`: the stats of runs pruned one by one.
void add_stats(PruneStats& into, const PruneStats& more);

// A window's memory blocks (one per frame, tokens x dim floats) with the pruned tokens and the
// dropped frames removed: what the driver re-injects. `cells[f]` is null for a frame without
// voxels (no depth or pose): all its tokens stay. Returned blocks keep their time order.
std::vector<std::vector<float>> prune_memory_blocks(const std::vector<int>& steps,
                                                    const std::vector<std::vector<float>>& blocks,
                                                    const std::vector<const CellVoxels*>& cells,
                                                    int grid, size_t dim,
                                                    const PruneOptions& options, PruneStats* stats);

}  // namespace edgevln::prune
