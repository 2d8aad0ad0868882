#include "prune/voxel-pruner.h"

#include <cmath>
#include <string>
#include <unordered_set>

namespace edgevln::prune {
namespace {

void check_inputs(const std::vector<MemoryFrame>& frames, const PruneOptions& o) {
  check_prune_options(o);
  for (size_t f = 0; f < frames.size(); ++f) {
    const std::string where = "prune::prune_memory: frame " + std::to_string(f);
    const CellVoxels* c = frames[f].cells;
    if (!c) throw Error(where + ": cells is null, expected the frame's cell voxels");
    if (c->keys.size() != c->valid.size())
      throw Error(where + ": " + std::to_string(c->keys.size()) + " keys but " +
                  std::to_string(c->valid.size()) + " valid flags, expected one of each per token");
    if (frames[f].step < 0)
      throw Error(where + ": step " + std::to_string(frames[f].step) + ", expected >= 0");
    if (f > 0 && frames[f].step < frames[f - 1].step)
      throw Error(where + ": step " + std::to_string(frames[f].step) + " after step " +
                  std::to_string(frames[f - 1].step) + ", expected frames in time order");
  }
}

std::vector<int> all_rows(size_t n) {
  std::vector<int> rows(n);
  for (size_t i = 0; i < n; ++i) rows[i] = static_cast<int>(i);
  return rows;
}

}  // namespace

PruneResult prune_memory(const std::vector<MemoryFrame>& frames, const PruneOptions& options) {
  PruneResult result;
  result.kept_rows.resize(frames.size());
  result.dropped.assign(frames.size(), false);
  result.stats.frames_in = static_cast<int>(frames.size());
  if (options.enabled) check_inputs(frames, options);
  for (const MemoryFrame& f : frames)
    if (!f.cells)
      throw Error("prune::prune_memory: cells is null, expected the frame's cell voxels");

  if (!options.enabled) {
    for (size_t f = 0; f < frames.size(); ++f) {
      result.kept_rows[f] = all_rows(frames[f].cells->size());
      result.stats.tokens_in += static_cast<int>(frames[f].cells->size());
    }
    result.stats.tokens_kept = result.stats.tokens_in;
    return result;
  }

  const int k = options.bucket_steps;
  // Steps are >= 0 and sorted, so a bucket is a contiguous run of frames.
  size_t end = frames.size();
  while (end > 0) {
    const int bucket = frames[end - 1].step / k;
    size_t begin = end - 1;
    while (begin > 0 && frames[begin - 1].step / k == bucket) --begin;
    // Newest to oldest: a frame's fate depends only on the more recent frames, which are
    // final by then. Voxels of a dropped frame are not recorded, so an older frame keeps its
    // tokens there and every voxel seen in the bucket stays represented unless its only
    // frames were dropped.
    std::unordered_set<int64_t> seen;
    for (size_t f = end; f-- > begin;) {
      const CellVoxels& c = *frames[f].cells;
      std::vector<int>& kept = result.kept_rows[f];
      for (size_t i = 0; i < c.size(); ++i)
        if (!c.valid[i] || seen.count(c.keys[i]) == 0) kept.push_back(static_cast<int>(i));
      const size_t n = c.size();
      // An empty frame has nothing to drop.
      if (n > 0 && static_cast<double>(kept.size()) <
                       static_cast<double>(options.min_kept_fraction) * static_cast<double>(n)) {
        result.dropped[f] = true;
        kept.clear();
        continue;
      }
      // Recorded after the whole frame: cells of one frame sharing a voxel all survive.
      for (size_t i = 0; i < n; ++i)
        if (c.valid[i]) seen.insert(c.keys[i]);
    }
    end = begin;
  }

  for (size_t f = 0; f < frames.size(); ++f) {
    result.stats.tokens_in += static_cast<int>(frames[f].cells->size());
    result.stats.tokens_kept += static_cast<int>(result.kept_rows[f].size());
    result.stats.frames_dropped += result.dropped[f] ? 1 : 0;
  }
  return result;
}

std::vector<size_t> independent_runs(const std::vector<int>& steps, const PruneOptions& options) {
  std::vector<size_t> ends;
  for (size_t f = 0; f < steps.size(); ++f) {
    const bool run_ends = f + 1 == steps.size() || !options.enabled ||
                          steps[f + 1] / options.bucket_steps != steps[f] / options.bucket_steps;
    if (run_ends) ends.push_back(f + 1);
  }
  return ends;
}

void add_stats(PruneStats& into, const PruneStats& more) {
  into.tokens_in += more.tokens_in;
  into.tokens_kept += more.tokens_kept;
  into.frames_in += more.frames_in;
  into.frames_dropped += more.frames_dropped;
}

std::vector<std::vector<float>> prune_memory_blocks(const std::vector<int>& steps,
                                                    const std::vector<std::vector<float>>& blocks,
                                                    const std::vector<const CellVoxels*>& cells,
                                                    int grid, size_t dim,
                                                    const PruneOptions& options,
                                                    PruneStats* stats) {
  if (steps.size() != blocks.size() || cells.size() != blocks.size())
    throw Error("prune::prune_memory_blocks: " + std::to_string(steps.size()) + " steps, " +
                std::to_string(blocks.size()) + " blocks and " + std::to_string(cells.size()) +
                " cell sets, expected one of each per memory frame");
  if (!options.enabled || blocks.empty()) return blocks;
  CellVoxels none;
  none.grid = grid;
  none.keys.assign(static_cast<size_t>(grid) * grid, 0);
  none.valid.assign(none.keys.size(), false);
  std::vector<MemoryFrame> frames;
  for (size_t f = 0; f < steps.size(); ++f)
    frames.push_back({steps[f], cells[f] ? cells[f] : &none});
  const PruneResult pruned = prune_memory(frames, options);
  std::vector<std::vector<float>> kept;
  for (size_t f = 0; f < blocks.size(); ++f) {
    if (pruned.dropped[f]) continue;
    std::vector<float> rows;
    for (int row : pruned.kept_rows[f]) {
      const size_t begin = static_cast<size_t>(row) * dim;
      if (begin + dim > blocks[f].size())
        throw Error("prune::prune_memory_blocks: memory frame " + std::to_string(f) + " has " +
                    std::to_string(blocks[f].size() / (dim ? dim : 1)) +
                    " rows, fewer than its cell grid");
      rows.insert(rows.end(), blocks[f].begin() + static_cast<std::ptrdiff_t>(begin),
                  blocks[f].begin() + static_cast<std::ptrdiff_t>(begin + dim));
    }
    kept.push_back(std::move(rows));
  }
  if (stats) *stats = pruned.stats;
  return kept;
}

}  // namespace edgevln::prune
