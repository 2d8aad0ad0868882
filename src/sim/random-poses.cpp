#include "sim/random-poses.h"

#include <algorithm>

#include "sim/random.h"

namespace edgevln::sim {

std::vector<AgentState> random_free_poses(const Scene& scene, int count, uint64_t seed) {
  const NavGrid& grid = scene.grid;
  const auto& free = grid.free_cells();
  if (std::none_of(free.begin(), free.end(), [](uint8_t f) { return f != 0; }))
    throw Error(scene.scene_id + ": no free cell to stand on");
  Rng rng(seed);
  std::vector<AgentState> poses;
  for (int k = 0; k < count; ++k) {
    int i = 0, j = 0;
    do {
      i = rng.uniform_int(0, grid.width() - 1);
      j = rng.uniform_int(0, grid.height() - 1);
    } while (!grid.is_free(i, j));
    const Vec2 p = grid.centre_of(i, j);
    AgentState state;
    state.position = {p.x, 0.0, p.z};
    state.yaw = rng.uniform(0.0, 2 * kPi);
    poses.push_back(state);
  }
  return poses;
}

}  // namespace edgevln::sim
