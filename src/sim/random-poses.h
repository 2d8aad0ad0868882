// Seeded random poses on a scene's free cells, uniform over the cells and the heading: views
// that belong to no route, for statistics of what the camera sees and for probes.
#pragma once

#include <cstdint>
#include <vector>

#include "sim/scene.h"

namespace edgevln::sim {

// `count` poses on the floor (y = 0, as every generated house); throws Error when the scene
// has no free cell.
std::vector<AgentState> random_free_poses(const Scene& scene, int count, uint64_t seed);

}  // namespace edgevln::sim
