// A CPU 2.5D raycaster for the procedural houses. Every solid is a vertical prism, and the
// camera has no pitch or roll, so all pixels of one image column share one horizontal ray:
// the solids that ray crosses are found once per column (sorted by entry), and each pixel
// then takes the nearest solid whose height range its ray meets (a side face at entry, or a
// top/bottom face inside), else the floor or the ceiling. This is exact perspective with
// correct occlusion. Shading: a fixed directional light plus ambient, per-room wall and
// floor colours with procedural patterns, edge lines on furniture, distance falloff.
#pragma once

#include <vector>

#include "edgevln/edgevln.h"
#include "sim/camera.h"
#include "sim/house.h"
#include "sim/surface-labels.h"

namespace edgevln::sim {

class Renderer {
 public:
  explicit Renderer(const House& house);  // the house must outlive the renderer
  // Renders RGB, metric z-depth and/or the surface labels (any pointer may be null) for the
  // agent's camera.
  void render(const AgentState& state, const CameraConfig& camera, Image* rgb, DepthImage* depth,
              SurfaceLabels* labels = nullptr) const;
  Observation observe(const AgentState& state, const CameraConfig& camera) const;

 private:
  int room_lookup(Vec2 p) const;

  const House& house_;
  // Coarse room-id grid (10 cm) for per-pixel floor colour look-ups.
  Rect grid_bounds_;
  int grid_w_ = 0, grid_h_ = 0;
  std::vector<int> room_grid_;
  // Per solid: its surface class and colour class when it is furniture.
  std::vector<uint8_t> furniture_surface_, furniture_colour_;
};

}  // namespace edgevln::sim
