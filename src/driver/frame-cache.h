// The frames an episode may still re-inject: per step the image (original for the faithful
// strategy; already resized to the tower's input for the fast one, which re-resizes to the
// same pixels), the embedding once computed, and the token cells' voxels for pruning.
#pragma once

#include <edgevln/edgevln.h>

#include <map>
#include <vector>

#include "driver/memory-schedule.h"
#include "prune/cell-geometry.h"

namespace edgevln::driver {

struct CachedFrame {
  Image image;
  std::vector<float> embedding;  // empty until encoded
  bool has_cells = false;
  prune::CellVoxels cells;
};

class FrameCache {
 public:
  void put(int step, CachedFrame frame);
  CachedFrame* find(int step);
  // Drops the frames no window starting at `now` or later can re-inject.
  void evict(int now, const WindowSchedule& schedule);
  void clear() { frames_.clear(); }
  DriverMemory memory() const;

 private:
  std::map<int, CachedFrame> frames_;
};

}  // namespace edgevln::driver
